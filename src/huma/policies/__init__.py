"""Policies by name (``make_policy("astar")``, ...; the registry is ``huma.policies.base.POLICIES``)
and the classical baselines: ``astar``, ``orca``, ``teacher``, ``explorer``."""

from huma.policies.base import (POLICIES, POLICY_NAMES, Policy, PolicyBase, PolicyEntry, as_policy, make_policy,
                                policy_entry)

__all__ = ["POLICIES", "POLICY_NAMES", "Policy", "PolicyBase", "PolicyEntry", "as_policy", "make_policy",
           "policy_entry"]
