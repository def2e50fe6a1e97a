"""``push-servo campaign``: seeded parking campaigns, locally or on Ray.

- ``runner``: the engines (a local process pool, Ray tasks), resume and
  the per-episode reports.
- ``outputs``: ``summary.json``, ``episodes.csv`` and ``campaign.png``.

The scenario distribution is ``Scenario.campaign`` (``CampaignConfig``),
drawn by ``push_servo.park.campaign``.
"""

from push_servo.campaign.runner import run_campaign, run_episode

__all__ = ["run_campaign", "run_episode"]
