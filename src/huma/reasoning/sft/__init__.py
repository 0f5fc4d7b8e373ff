"""Training the reasoner: SFT datasets (``data``), fine-tuning (``train``), tiny offline models
(``tiny``), dataset evaluation (``evaluate``) and LoRA parameter counts (``params``).

Everything here imports transformers lazily (``pip install 'huma[vlm]'``).
"""
