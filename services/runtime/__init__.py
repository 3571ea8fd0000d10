"""What every service shares, no algorithm: settings, bus, health, lifecycle, launcher."""

from .bus import Bus, Subscription, TypedPublisher
from .health import HealthReporter
from .service import Service, ServiceThread, run_service, setup_logging, wait_until
from .session import BusConfigError, free_tcp_port, open_session, zenoh_config
from .settings import ServiceSettings, SettingsError, load_settings

__all__ = [
    "Bus",
    "Subscription",
    "TypedPublisher",
    "HealthReporter",
    "Service",
    "ServiceThread",
    "run_service",
    "setup_logging",
    "wait_until",
    "BusConfigError",
    "free_tcp_port",
    "open_session",
    "zenoh_config",
    "ServiceSettings",
    "SettingsError",
    "load_settings",
]
