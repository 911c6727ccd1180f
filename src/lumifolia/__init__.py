"""lumifolia: real-time vegetation rendering under real HDR skies with physically grounded light."""

__version__ = "0.1.0"
