"""A request's images: an input sent in many requests is hashed and encoded once, to the same bytes."""

from __future__ import annotations

import numpy as np

import apvlm.vlm.request as request_module
from apvlm.vlm import ImageEncoding, ImageInput, Request, make_client
from apvlm.vlm.conversation import ImagePart
from apvlm.vlm.image import encode_image, image_sha256


def test_an_input_sent_again_is_hashed_and_encoded_once_to_what_a_fresh_one_gives(monkeypatch):
    made = {"hash": 0, "encode": 0}

    def counted(name, f):
        def g(*args):
            made[name] += 1
            return f(*args)

        return g

    monkeypatch.setattr(request_module, "image_sha256", counted("hash", image_sha256))
    monkeypatch.setattr(request_module, "encode_image", counted("encode", encode_image))
    pixels = np.random.default_rng(1).integers(0, 255, size=(60, 80, 3), dtype=np.uint8)
    home = ImageInput(pixels, "The home view")
    client = make_client("human")
    sent = []
    for view in range(3):
        other = np.full_like(pixels, view)
        prepared = client.prepare(Request("analyzer", {"query": "q"}, [(other, "Current view"), home]))
        sent.append(prepared)
        images = [p.image for p in prepared.conversation[0].parts if isinstance(p, ImagePart)]
        assert prepared.image_hashes == (image_sha256(other), image_sha256(pixels))
        assert images[1] == encode_image(pixels, client.image)
    assert made == {"hash": 3 + 1, "encode": 3 + 1}  # each fresh view once, the home view once
    # another encoding is made once too, beside the first
    assert home.encoded(ImageEncoding(format="png")) == encode_image(pixels, ImageEncoding(format="png"))
    assert home.encoded(ImageEncoding(format="png")) is home.encoded(ImageEncoding(format="png"))
    assert made["encode"] == 3 + 2
