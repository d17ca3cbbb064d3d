"""puma_contact: ARHFPC on a MuJoCo PUMA 560 pressing a compliant Z-plane."""

from puma_contact._compile_cache import drop_stale_cache

__version__ = "0.1.0"

drop_stale_cache()
