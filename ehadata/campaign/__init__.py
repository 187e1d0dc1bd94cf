"""Monte-Carlo campaigns: a base scenario, sweeps and fault classes, expanded into runs.

* :mod:`~ehadata.campaign.spec` parses and checks campaign files;
* :mod:`~ehadata.campaign.distributions` holds the random draws and grids;
* :mod:`~ehadata.campaign.paths` addresses scenario fields by dotted paths;
* :mod:`~ehadata.campaign.plan` turns a campaign into validated, seeded runs.
"""

from ehadata.campaign.plan import Planner, RunPlan, noise_seed, plan_runs, run_seed_sequence
from ehadata.campaign.spec import (
    ALWAYS_STORED,
    DEFAULT_GROUPS,
    SPLIT_NAMES,
    Campaign,
    FaultClass,
    Splits,
    Sweep,
    campaign_from_dict,
    campaign_from_text,
    load_campaign,
)

__all__ = [
    "ALWAYS_STORED", "DEFAULT_GROUPS", "SPLIT_NAMES", "Campaign", "FaultClass", "Planner", "RunPlan",
    "Splits", "Sweep", "campaign_from_dict", "campaign_from_text", "load_campaign",
    "noise_seed", "plan_runs", "run_seed_sequence",
]
