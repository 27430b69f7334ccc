"""The links `transition-study run` prints: the Prolific template is labelled as such (opened
as it is it answers 422) and the test link beside it opens a session."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from app.commands.run import links


def _urls(text: str) -> dict[str, str]:
    found = dict(re.findall(r"^([A-Z][A-Za-z ]+):\s+(http\S+)$", text, re.M))
    return {k.strip(): v.removeprefix("http://testserver") for k, v in found.items()}


def test_printed_links_open_as_labelled(client: TestClient) -> None:
    text = links("http://testserver", "demo", "0123abcd")
    urls = _urls(text)
    assert set(urls) == {
        "Participant link",
        "Prolific template",
        "Prolific test link",
        "Anonymous link",
    }
    assert "paste into Prolific's study URL" in text
    assert "it counts as a participant" in text
    assert client.get(urls["Prolific template"]).status_code == 422  # the placeholders
    test = client.get(urls["Prolific test link"])
    assert test.status_code in (200, 303), test.text
    assert client.get(urls["Anonymous link"]).status_code in (200, 303)
    label = client.get(urls["Participant link"].replace("YOUR-LABEL", "pilot-1"))
    assert label.status_code in (200, 303)
