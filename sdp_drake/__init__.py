"""sdp-drake: the skill-conditioned diffusion policy (SDP) inside Drake's systems framework.

The torch policy (``sdp_drake.policy``) imports without Drake; the Drake side lives in
``sdp_drake.systems``.
"""

__version__ = "0.1.0"
