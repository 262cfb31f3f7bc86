"""Server settings: one frozen value built from ``PREDNAV_*`` environment variables or flags.

Nothing here reads the environment at import time; ``Settings.from_env()`` does, when called
(``prednav serve`` overlays its flags). Tests build their own ``Settings(home=tmp_path, ...)``.
"""

from __future__ import annotations

import logging
import os
import secrets
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from stack.core import ConfigError
from stack.runtime.missions import MISSIONS_DIR

log = logging.getLogger(__name__)

ENV_PREFIX = "PREDNAV_"
MIN_TOKEN_CHARS = 16  # a bearer token shorter than this is refused (a generated one has 43)


@dataclass(frozen=True, slots=True)
class Settings:
    """Everything ``create_app`` needs; paths are resolved, limits validated."""

    # The data dir (PREDNAV_HOME / --home): SQLite file, logs, token, models, datasets. The one source
    # of it for the server: create_app, the model listing and the worker process all get this value.
    home: Path = Path("prednav-data")
    token: str | None = None  # bearer token of mutating calls (PREDNAV_TOKEN); None: read/generate home/token
    host: str = "127.0.0.1"  # PREDNAV_HOST
    port: int = 8000  # PREDNAV_PORT
    viser_port: int = 8080  # PREDNAV_VISER_PORT (the live 3D view; served by the viser publisher)
    missions_dir: Path = MISSIONS_DIR  # mission and experiment TOML files (PREDNAV_MISSIONS_DIR)
    cors_origins: tuple[str, ...] = ()  # allowed browser origins; empty: CORS closed (PREDNAV_CORS_ORIGINS)
    v_max_ceiling: float = 6.0  # largest v_max a request may ask for [m/s] (PREDNAV_V_MAX_CEILING)
    max_body_bytes: int = 64 * 1024  # larger request bodies get 413
    start_worker: bool = True  # False: API only (no trials run); for schema and input tests
    worker_restart_delay_s: float = 0.5  # pause before a crashed worker is restarted
    estop_ack_timeout_s: float = 0.5  # how long POST /api/estop waits for the worker's brake ack
    # A worker that sends nothing (no heartbeat, no event) for this long is declared hung: it is
    # killed (the simulated car stops with it; the real car's VESC brakes on its own firmware
    # command timeout), its trial ends as ``error`` and a new worker starts (docs/reliability.md).
    worker_hang_timeout_s: float = 0.4  # PREDNAV_WORKER_HANG_TIMEOUT_S
    # The allowed silence in a trial's set-up (dispatched, its loop not ticked yet: the car at rest),
    # where one C call may hold the GIL, and so the heartbeat, for longer (server/hang_watch.py);
    # never less than worker_hang_timeout_s.
    worker_setup_timeout_s: float = 5.0  # PREDNAV_WORKER_SETUP_TIMEOUT_S
    # Bytes kept in home/.reserve and released when a write finds the disk full, so that the
    # results in hand can still be recorded with their cause (0: none). docs/reliability.md
    storage_reserve_bytes: int = 4 * 1024 * 1024
    start_viewer: bool = False  # run the viser 3D view on viser_port (prednav serve turns it on)
    # Hostile clients (docs/hostile-input.md). Host names a browser may use to reach /api/stream and
    # the 3D view besides IP literals and localhost (a DNS-rebinding page sends its own name), and
    # the bind address of the 3D view (viser checks neither Origin nor Host: loopback by default).
    allowed_hosts: tuple[str, ...] = ()  # PREDNAV_ALLOWED_HOSTS, comma-separated
    viser_host: str = "127.0.0.1"  # PREDNAV_VISER_HOST
    body_timeout_s: float = 10.0  # a request body not complete this long after its headers gets 408
    auth_free_failures: int = 5  # wrong tokens in a row a client may send before it is made to wait
    auth_max_backoff_s: float = 30.0  # the longest wait (doubling from 1 s) after wrong tokens [s]
    # GET /api/status per client address (token bucket, bursts of two seconds' worth): beyond it 429 with
    # Retry-After, so a runaway poller cannot starve the control routes (docs/reliability.md). The
    # console polls every 2 s and follows /api/stream. 0: no limit. PREDNAV_STATUS_RATE_PER_S
    status_rate_per_s: float = 20.0
    # The real car (vehicle "vesc"): set either to enable it (server/hardware.py). The file is a
    # racecar.toml (stack/vehicle/vesc; it also says where the mapper bridge listens); the port
    # overrides its [vesc].port. Neither set: vesc trials answer 422.
    hardware_config: Path | None = None  # PREDNAV_HARDWARE_CONFIG / --hardware-config
    vesc_port: str | None = None  # PREDNAV_VESC_PORT / --vesc-port (e.g. /dev/sensors/vesc, a pty)

    def __post_init__(self) -> None:
        object.__setattr__(self, "home", Path(self.home).expanduser().resolve())
        object.__setattr__(self, "missions_dir", Path(self.missions_dir).expanduser().resolve())
        if self.hardware_config is not None:
            object.__setattr__(self, "hardware_config", Path(self.hardware_config).expanduser().resolve())
        if self.vesc_port is not None and not self.vesc_port.strip():
            raise ConfigError("Settings.vesc_port (PREDNAV_VESC_PORT) must not be empty")
        for name in ("port", "viser_port"):
            value = getattr(self, name)
            if not 0 <= value <= 65535:
                raise ConfigError(f"Settings.{name} must be a TCP port in [0, 65535], got {value}")
        if not 0 < self.v_max_ceiling <= 20:
            raise ConfigError(f"Settings.v_max_ceiling must be in (0, 20] m/s, got {self.v_max_ceiling}")
        if self.max_body_bytes < 1024:
            raise ConfigError(f"Settings.max_body_bytes must be >= 1024, got {self.max_body_bytes}")
        if not 0.05 <= self.worker_hang_timeout_s <= 30:
            raise ConfigError("Settings.worker_hang_timeout_s (PREDNAV_WORKER_HANG_TIMEOUT_S) must be in "
                              f"[0.05, 30] s, got {self.worker_hang_timeout_s}")
        if not 0.05 <= self.worker_setup_timeout_s <= 600:
            raise ConfigError("Settings.worker_setup_timeout_s (PREDNAV_WORKER_SETUP_TIMEOUT_S) must be in "
                              f"[0.05, 600] s, got {self.worker_setup_timeout_s}")
        if self.storage_reserve_bytes < 0:
            raise ConfigError(f"Settings.storage_reserve_bytes must be >= 0, got {self.storage_reserve_bytes}")
        if self.token is not None and len(self.token) < MIN_TOKEN_CHARS:
            raise ConfigError(f"Settings.token (PREDNAV_TOKEN) must be at least {MIN_TOKEN_CHARS} characters "
                              f"(got {len(self.token)}); e.g. python -c 'import secrets; "
                              f"print(secrets.token_urlsafe(32))'")
        if not 0.5 <= self.body_timeout_s <= 300:
            raise ConfigError(f"Settings.body_timeout_s must be in [0.5, 300] s, got {self.body_timeout_s}")
        if self.auth_free_failures < 1 or not 1 <= self.auth_max_backoff_s <= 3600:
            raise ConfigError("Settings.auth_free_failures must be >= 1 and auth_max_backoff_s in [1, 3600] s")
        if not 0 <= self.status_rate_per_s <= 100_000:
            raise ConfigError("Settings.status_rate_per_s (PREDNAV_STATUS_RATE_PER_S) must be in [0, 100000] "
                              f"requests/s (0: no limit), got {self.status_rate_per_s}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, **overrides: object) -> Settings:
        """Settings from ``PREDNAV_*`` variables; keyword ``overrides`` (flags) win when not None."""
        env = os.environ if environ is None else environ
        kw: dict[str, object] = {}
        simple = {"HOME": ("home", Path), "TOKEN": ("token", str), "HOST": ("host", str),
                  "PORT": ("port", int), "VISER_PORT": ("viser_port", int),
                  "MISSIONS_DIR": ("missions_dir", Path), "V_MAX_CEILING": ("v_max_ceiling", float),
                  "HARDWARE_CONFIG": ("hardware_config", Path), "VESC_PORT": ("vesc_port", str),
                  "WORKER_HANG_TIMEOUT_S": ("worker_hang_timeout_s", float), "VISER_HOST": ("viser_host", str),
                  "WORKER_SETUP_TIMEOUT_S": ("worker_setup_timeout_s", float),
                  "STATUS_RATE_PER_S": ("status_rate_per_s", float)}
        for key, value in env.items():
            if not key.startswith(ENV_PREFIX):
                continue
            name = key.removeprefix(ENV_PREFIX)
            if name in simple:
                attr, conv = simple[name]
                try:
                    kw[attr] = conv(value)
                except ValueError:
                    raise ConfigError(f"{key}={value!r}: expected {conv.__name__}") from None
            elif name == "CORS_ORIGINS":
                kw["cors_origins"] = tuple(o.strip() for o in value.split(",") if o.strip())
            elif name == "ALLOWED_HOSTS":
                kw["allowed_hosts"] = tuple(h.strip().lower() for h in value.split(",") if h.strip())
        kw.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**kw)  # type: ignore[arg-type]

    @property
    def vesc_configured(self) -> bool:
        """True when vehicle "vesc" trials may run (a hardware config or a VESC port is set)."""
        return self.hardware_config is not None or self.vesc_port is not None

    @property
    def db_path(self) -> Path:
        return self.home / "prednav.sqlite"

    @property
    def logs_dir(self) -> Path:
        return self.home / "logs"

    @property
    def models_dir(self) -> Path:
        return self.home / "models"

    @property
    def token_path(self) -> Path:
        return self.home / "token"

    @property
    def reserve_path(self) -> Path:
        return self.home / ".reserve"


def resolve_token(settings: Settings) -> tuple[str, bool]:
    """The bearer token: the configured one, else home/token, generated (0600) on first start.

    Returns (token, generated_now).
    """
    if settings.token is not None:
        return settings.token, False
    path = settings.token_path
    if path.is_file():
        token = path.read_text().strip()
        if len(token) >= MIN_TOKEN_CHARS:
            return token, False
        if token:  # someone wrote a short one by hand: say so rather than replace it behind their back
            raise ConfigError(f"{path} holds a token of {len(token)} characters; at least {MIN_TOKEN_CHARS} "
                              f"are needed: write a longer one, or delete the file to have one generated")
        log.warning("%s holds no usable token; generating a new one", path)
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    return token, True
