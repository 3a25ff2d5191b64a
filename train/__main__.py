"""``python -m train experiment=<name> [key=value ...]``: train a model family."""

import hydra
from omegaconf import DictConfig

from train.run import run_cli, train


@hydra.main(version_base="1.3", config_path="../configs", config_name="train")
def main(cfg: DictConfig) -> None:
    run_cli(train, cfg)


if __name__ == "__main__":
    main()
