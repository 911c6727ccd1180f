"""Texture unit assignment shared by the passes (one place, so passes never collide)."""

UNIT_COLOR = 0
UNIT_NORMAL = 1
UNIT_TRANSFER = 2
UNIT_ENV = 3
UNIT_SHADOW = 4
UNIT_IMAGE = 5  # sky map / HDR input of full-screen passes
UNIT_IMP_ALBEDO = 6
UNIT_IMP_NORMAL = 7
UNIT_IMP_TRANSMIT = 8
UNIT_IMP_TRANSFER = 9
UNIT_GROUND_ALBEDO = 10  # ground material (terrain): detail albedo array
UNIT_GROUND_NORMAL = 11  # and its normal array
UNIT_IMP_SUN = 23  # impostor: level 0's sun visibility per texel over sun directions
