"""Campaigns: many seeded missions (or batch reconstructions) as Ray tasks, results in Parquet.

``spec`` reads a campaign file into missions (factors, levels, seeds, design: full factorial,
orthogonal array, random draws; core/campaign_design.py), ``factors`` maps a factor's level to
a key of the fly or scene file, ``tasks`` flies one mission as ``orbitscan fly`` does,
``cluster`` starts or joins Ray, ``engine`` streams the rows to io/campaign_results.py.
"""

from orbitscan.app.campaign.engine import (
    CampaignOutcome,
    code_version,
    reconstruct_runs,
    replay_command,
    run_campaign,
)
from orbitscan.app.campaign.spec import Campaign, Mission, load_campaign, parse_campaign

__all__ = [
    "Campaign",
    "CampaignOutcome",
    "Mission",
    "code_version",
    "load_campaign",
    "parse_campaign",
    "reconstruct_runs",
    "replay_command",
    "run_campaign",
]
