"""CasADi plant models, installed as ``ferl_ctrl.models``.

Each model module writes its physics once, symbolically, and builds a
:class:`ferl_ctrl.Plant` from it with ``plant(...)``.
"""
