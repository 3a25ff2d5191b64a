"""The training framework: Lightning tasks, callbacks and the ``python -m train`` / ``train.eval`` entry points."""
