"""``python -m train.eval experiment=<name> ckpt_path=<file|last|best> [data.split=test]``."""

import hydra
from omegaconf import DictConfig

from train.run import evaluate, run_cli


@hydra.main(version_base="1.3", config_path="../configs", config_name="eval")
def main(cfg: DictConfig) -> None:
    run_cli(evaluate, cfg)


if __name__ == "__main__":
    main()
