"""Shared cores for the ux tests: the paper site's knowledge core and its whole-site model."""

from __future__ import annotations

from typing import Any

import pytest

from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.viz.render import SiteModel, merge_databases


@pytest.fixture(scope="module")
def paper_core() -> KnowledgeCore:
    return KnowledgeCore(resolve_site("paper").turtle, site_name="paper")


@pytest.fixture(scope="module")
def paper_model(paper_core: Any) -> SiteModel:
    return merge_databases(paper_core.ondemand(r) for r in paper_core.robots())
