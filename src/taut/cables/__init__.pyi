from .base import CableModel as CableModel
from .catenary import SaggingCable as SaggingCable
from .properties import CableProperties as CableProperties
from .straight import ElasticCable as ElasticCable
from .straight import IdealCable as IdealCable
