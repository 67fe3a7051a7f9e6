"""Training the termination classifier: procedural and KTH episodes → labelled snapshots → EfficientNet-B1.

``labels`` holds the published auto-labelling rule, ``generate`` the dataset, ``train`` the fine-tuning
and ``evaluate`` the check on a labelled folder of map images. Each has its own Hydra config in ``conf/``
(``evaluate`` takes plain arguments). See ``MODEL_CARD.md`` for the shipped checkpoint.
"""
