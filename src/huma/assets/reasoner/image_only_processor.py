"""Qwen3-VL's processor without its video processor, in a file that imports transformers only.

The stock ``Qwen3VLProcessor`` insists on a video processor, which needs torchvision, and
torchvision does not work beside huma's CPU torch. huma loads this class through
``huma.reasoning.qwen.load_processor``. A model directory huma saves also holds a copy of this
file, named in its ``processor_config.json`` ``auto_map`` (``huma.reasoning.qwen.make_servable``),
so that a server that loads processors with ``AutoProcessor`` (``transformers serve DIR
--trust-remote-code``, docs/vlm.md, *Serving the reasoner*) gets this processor too, and with it
the image, instead of a bare tokenizer that drops it. Being copied into model directories, the
file must not import huma.
"""

from transformers import Qwen3VLProcessor
from transformers.processing_utils import ProcessorMixin


class Qwen3VLImageOnlyProcessor(Qwen3VLProcessor):
    """``Qwen3VLProcessor`` minus the video processor (sub-processors come from ``__init__``)."""

    attributes = ["image_processor", "tokenizer"]
    image_processor_class = "AutoImageProcessor"
    tokenizer_class = "AutoTokenizer"

    def __init__(self, image_processor=None, tokenizer=None, chat_template=None, **kwargs):
        def token(name: str, default: str) -> tuple[str, int]:
            text = getattr(tokenizer, name, None) or default
            return text, tokenizer.convert_tokens_to_ids(text)

        self.image_token, self.image_token_id = token("image_token", "<|image_pad|>")
        self.video_token, self.video_token_id = token("video_token", "<|video_pad|>")
        ProcessorMixin.__init__(self, image_processor, tokenizer, chat_template=chat_template)
        self.vision_start_token, self.vision_start_token_id = token("vision_start_token", "<|vision_start|>")
        self.vision_end_token, self.vision_end_token_id = token("vision_end_token", "<|vision_end|>")
