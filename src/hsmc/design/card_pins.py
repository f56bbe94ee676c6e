"""SHA-256 of each built-in system's shipped design results (``hsmc/design/cards/NAME.json``),
written by ``python -m hsmc.design.derived --write``: a file whose bytes differ is not used."""

PINS = {
    "acrobot": "18ba247cef63df0601d87a4dfced2274b1378a37ba6ea1e718e7b1a4fe83d37a",
    "cart-pole": "b1ef79a9e4df9f684ea8f2f5cd5ce91610ac48dd1caef6326c53c7c2e59d2b67",
    "crane": "60a54b785730afb6164d709f5b49452cc1950c8241a88bdf6509b8e6f33dbde7",
    "furuta": "e5a5fc3cb8c4580e8741c5b187c6a8467d9f6f5cc230996851cac3f702630198",
    "inertia-wheel": "2bba132005e3e62a0d9b930da1cb52465f54f3d8cc3c720c44ea2d2d148cbfc8",
    "pendubot": "0fa6d0ade824d99fd6c5f2db9c3c762c0c19d0af01c5be06cb8702e7ab0fce61",
    "quadrotor-stand": "62e62d4f96e4050ec91231cb9d9321f6b818df423992f3fccc6c3060144972fb",
    "tora": "7d4dfc08479d5ad7749ed6b89725faff7d60bf5b51bbeb2f231d03c5f0cec37f",
}
