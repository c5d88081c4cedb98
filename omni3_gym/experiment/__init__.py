"""Training, evaluation and recording of policies (needs the ``train`` extra)."""
