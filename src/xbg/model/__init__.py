"""The XBG network: YOLOv8n RGB backbone, depth CNN, fusion, proprio MLP, LSTM; checkpoints."""

from xbg.model.backbone import BackboneConfig, YoloBackbone
from xbg.model.config import ModelConfig, model_preset
from xbg.model.xbg_net import NetOutputs, XBGNet, count_parameters

__all__ = ["BackboneConfig", "ModelConfig", "NetOutputs", "XBGNet", "YoloBackbone", "count_parameters", "model_preset"]
