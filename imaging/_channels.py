"""The colour channels a frame source can read (no imports: the command line's choices)."""

#: luminance (ITU-R 601), one channel, or a channel's excess over the mean of the
#: other two (``red-excess = R - (G + B) / 2``, clipped at 0: a red line on a white target)
CHANNELS = ("luminance", "red", "green", "blue", "red-excess", "green-excess", "blue-excess")
