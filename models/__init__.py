"""Plain torch ``nn.Module`` architectures (no Lightning, no data code) and torch geometry ops."""

from models.registry import create_model, list_models, register_model

__all__ = ["create_model", "list_models", "register_model"]
