"""The radio link: the channel h(p) from the base station to every point, and its SNR.

- :mod:`.antenna`: the BS uniform linear array (wavelength, element offsets, steering vectors).
- :mod:`.beamforming`: reference-antenna and zero-forcing (eq. 20) gains, SNR in dB.
- :mod:`.pathloss`: free-space and WINNER II A1 path loss, obstacle losses along the BS ray.
- :mod:`.channel`: :class:`~.channel.ChannelMap` (h, SNR maps, ``channel.npz``), the model
  registry and :func:`~.channel.compute_channel_map`.
- :mod:`.models`: the channel models, each registering itself (importing this package
  registers them all).

May import: hpfcan.errors, hpfcan.scenario
"""

from hpfcan.radio import models  # noqa: F401  (registers every channel model)
