"""Monte-Carlo campaigns: campaign files, per-run seeds, executors, the result store, summaries.

Data flow: :mod:`.spec` (campaign file -> run specs, seeds from :mod:`.seeds`) ->
:mod:`.executors` (process pool or Dask, running :func:`.worker.execute`) -> :mod:`.store`
(one atomic file per run, ``runs.parquet``) -> :mod:`.summary` (per-case statistics).
"""

from missionsim.campaign.model import Campaign, RunSpec
from missionsim.campaign.runner import CampaignOutcome, execute_campaign, run_campaign
from missionsim.campaign.spec import load_campaign

__all__ = ["Campaign", "CampaignOutcome", "RunSpec", "execute_campaign", "load_campaign",
           "run_campaign"]
