from __future__ import annotations

import pytest

from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site


@pytest.fixture(scope="module")
def paper_turtle() -> str:
    return resolve_site("paper").turtle


@pytest.fixture
def kcore(paper_turtle: str) -> KnowledgeCore:
    return KnowledgeCore(paper_turtle, site_name="paper")
