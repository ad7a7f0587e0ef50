"""Policies in another process: the ``xbg-policy-1`` protocol, its client and its server.

``protocol`` (framing, numpy and the standard library only), ``client.RemotePolicy`` (a loop
policy that asks a server every tick: ``xbg eval --policy-server``), ``server.serve`` (``xbg
serve``, ``examples/lerobot_policy_server.py``).
"""
