"""Typed errors of the handnet package; each says what is wrong and where."""


class HandNetError(Exception):
    """Base class of the handnet package's errors."""


class DepthSourceError(HandNetError):
    """A depth source that cannot deliver frames: names the folder, file or device."""


class CameraUnavailableError(DepthSourceError):
    """No device could be opened through any OpenCV backend that gives raw depth."""


class DepthFormatError(DepthSourceError, ValueError):
    """A frame that is not raw 16-bit depth (8-bit colour, wrong size): names the source."""


class SegmentationError(HandNetError):
    """No hand inside the capture volume: names the volume and what was found."""


class DatasetFormatError(HandNetError, ValueError):
    """A dataset file or image folder that cannot be read: names the file and the field."""


class ModelFormatError(HandNetError, ValueError):
    """A saved network that cannot be loaded: names the file and the field."""


class ModelShapeError(ModelFormatError):
    """A saved network whose weight shapes do not match its header or the expected sizes."""


class TrainingError(HandNetError, ValueError):
    """Training data or parameters that cannot be used: names the parameter or array."""


class HandModelError(HandNetError):
    """The MuJoCo hand model or its keyframes cannot be loaded or posed: names file or joint."""
