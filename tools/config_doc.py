"""Write docs/config.md from dfid.campaign.spec (a test checks it is current)."""

from __future__ import annotations

from pathlib import Path

from dfid.campaign.reference import markdown

if __name__ == "__main__":
    out = Path(__file__).resolve().parents[1] / "docs" / "config.md"
    out.write_text(markdown() + "\n")
    print(f"wrote {out}")
