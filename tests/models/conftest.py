"""Model tests run on 2 CPU threads at most."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(min(2, torch.get_num_threads()))
