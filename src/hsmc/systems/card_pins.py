"""SHA-256 of each shipped model card (``hsmc/systems/cards/NAME.json``),
written by ``python -m hsmc.systems.card --write``: a card whose bytes differ is not used."""

PINS = {
    "acrobot": "035d9a1af19a9927233bedb72cafc726d9c4c91614cc044ab547754016177f24",
    "cart-pole": "7d0e96ce13148119b95d04ba7a64eed90ffc7e45f47fadf8da331ca0340875fc",
    "crane": "af2768f61b1fdcd39ded09c415283fcfa2d1baac6a7d9d873b5bbec7b42bba99",
    "furuta": "65876344f6923dd6328e1ab599aff81a9579225a79ff2e6562e02434e7158e51",
    "inertia-wheel": "8f8a8eb6f2b15338bd99d524200ee6900dc2155d5223b08e999fe567951269c6",
    "pendubot": "43a1bf87daff733a2b00c1a923429c371ae22b763b47b58eea8ddbacc065b7db",
    "quadrotor-stand": "1a7ff069174dcdd39ded0ea149bb8eae137faa09eecdddd58e256ad5be542a80",
    "tora": "0961ff77eb64a5bb225e36ad617798a5a88fb26df572499e679375f018affa4d",
}
