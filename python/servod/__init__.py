"""servod in Python: the plant contract's payloads (`wire`, generated from
shm_types), a driver side (`Driver`, `Watchdog`), a camera side on the image
service (`ImagePublisher`, `ImageSubscriber`) and a client side (`Client`)
over the `iceoryx2` package."""

from . import wire
from .client import Client, NotRunning, Refused
from .driver import Driver, Watchdog
from .image import ImagePublisher, ImageSubscriber

__all__ = ["wire", "Client", "Driver", "Watchdog", "NotRunning", "Refused", "ImagePublisher", "ImageSubscriber"]
