"""puma_contact: ARHFPC on a MuJoCo PUMA 560 pressing a compliant Z-plane.

The Python API (docs/api.md): `run`, `resolved_settings`, `read_recording`, `stream_recording`, `run_compare`,
`run_sweep`, `GridOptions`, `register_controller`; imported on first use, so that the
command line starts fast.
"""

from puma_contact._runtime import early as _early

_early.hold()  # first: a signal while the command line loads is noted, not a traceback

from puma_contact._runtime import compile_cache as _compile_cache

__version__ = "0.1.0"

_API = (
    "run",
    "resolved_settings",
    "read_recording",
    "Recording",
    "stream_recording",
    "StreamedRecording",
    "RunResult",
    "GridOptions",
    "run_compare",
    "run_sweep",
    "register_controller",
    "RerunTargets",
)


def __getattr__(name: str):
    if name in _API:
        from puma_contact import api

        return getattr(api, name)
    raise AttributeError(f"module 'puma_contact' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's own names and the lazy API's, so that tab completion offers `run`."""
    return sorted({*globals(), *_API})


_compile_cache.install()
if not _early.is_command_line():
    _early.release()
