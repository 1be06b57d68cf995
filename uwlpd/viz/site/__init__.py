"""The static dataset browser (``uwlpd browse``): an index, a page per trial and per calibration.

Works from ``file://`` and any static host: plain HTML, one style sheet and one script written
for it, data embedded in each page, pictures beside them. See ``docs/browse.md``.
"""

from uwlpd.viz.site.build import SiteReport, build_site
from uwlpd.viz.site.params import SiteParams

__all__ = ["SiteParams", "SiteReport", "build_site"]
