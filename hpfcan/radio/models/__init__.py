"""The channel models; importing this package registers every one of them.

Each model is a module that builds the per-cell channel arrays for a scenario and registers
its builder with :func:`hpfcan.radio.channel.register_channel_model` under the name a scenario
gives as ``channel.model``:

==============  ==================================================================
``free_space``  Friis path loss plus obstacle losses, no fading (:mod:`.geometric`)
``log_distance`` WINNER II A1 path loss plus obstacle losses, no fading (:mod:`.geometric`)
``winner2_a1``  the full WINNER II A1 model with small-scale fading (:mod:`.winner`)
``file``        a map from outside: ``channel.npz``, CSV or parquet (:mod:`.file`)
``sionna_rt``   ray-traced radio maps of the room in 3-D, Sionna RT (:mod:`.sionna_rt`,
                the scene from :mod:`.room_scene`; the optional extra ``hpfcan[sionna]``)
==============  ==================================================================

A new model is a new module here that registers itself, plus its import below; the
dispatcher in :mod:`hpfcan.radio.channel` never names a model.

May import: hpfcan.errors, hpfcan.scenario, hpfcan.radio
"""

from hpfcan.radio.models import file, geometric, sionna_rt
from hpfcan.radio.models.winner import model as winner_model

__all__ = ["file", "geometric", "sionna_rt", "winner_model"]
