"""SHA-256 of each shipped model card (``hsmc/systems/cards/NAME.json``),
written by ``python -m hsmc.systems.card --write``: a card whose bytes differ is not used."""

PINS = {
    "acrobot": "f749a6fba840d248e1c2a66ced8f18f8c747dfc7ea1f886b4829e71c2fbdcbc3",
    "cart-pole": "e575c9b11603692f8d77d85799fabb17b34dc8e03bcb31bc40297865d016165b",
    "crane": "f8a34b4975e230651642998d9bbfea78b782585c900722112030f119567d9749",
    "furuta": "23adcd0c9e88d1952161326f33fa1eccf656a4ebada10676b75db7ba71e5f616",
    "inertia-wheel": "68d0e7d4b4217c95e1ebcc2acae6e5c8c064402f8933fbcae248fc6c39795c19",
    "pendubot": "c814db916db77ea715a1980264164f1f5727ce7aab5cc33cb90f9bea894b39d0",
    "quadrotor-stand": "627c25b96cdaf0c0561d1682b53b68db5fe1289d75504e66207efe57e3a84bda",
    "tora": "89d51a2583c3d941c4cdd9316f69d9f803ee3b42c089f371767fa98656138917",
}
