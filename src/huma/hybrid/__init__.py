"""HUMA, the hybrid (paper section 3): the fast policy drives, the reasoner is asked when it matters.

``switch`` (PSC_W and the other triggers), ``plan_queue`` (executing and dropping plans),
``timing`` (freeze / pause / realistic and the latency models), ``reasoners`` (reasoners by name),
``vlm_policy`` (the reasoner-only ``vlm`` policy), ``controller`` (the ``huma`` policy) and
``rollout_data`` (SFT data from teacher- or hybrid-driven roll-outs).
"""
