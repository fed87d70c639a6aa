"""Robot posture streaming and footstep planning; pure Python, numpy and pyserial."""
