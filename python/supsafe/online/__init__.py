"""Online training on a car: the transport-independent trainer, state estimation, the real-time driver, message conversions."""
