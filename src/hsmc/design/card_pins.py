"""SHA-256 of each built-in system's shipped design results (``hsmc/design/cards/NAME.json``),
written by ``python -m hsmc.design.derived --write``: a file whose bytes differ is not used."""

PINS = {
    "acrobot": "4bb0c9f7129b9480ed9bc7b82a2c9a86b9c6dc90cefe3dbe8b9deabad9ce5a4c",
    "cart-pole": "8e7f98e96879b813a2bdc1e8e74ff144a754f78616dcd696dd9486aa7c3bb443",
    "crane": "f7392d1e2254990d499e06dd61ac92d989a15baa444dfba12ca1ec6153880c1e",
    "furuta": "44b011bf8a68e1a9b727576bcb37632100a7de0020b05c81fb3b8c67780fd4d4",
    "inertia-wheel": "8cd76cb82e5ec5f16f4be9e1232fcd97b1f13b0d3a0bbd32a78ca4f6f28018f7",
    "pendubot": "f89adb4d6b6b2f38086deec9882c3a8ce681d81e5824e65e4dbdcb9f2efde273",
    "quadrotor-stand": "154ad6ccd9bfb46cb92dee50527fcf4c0e686f960666e9eba74767996443371e",
    "tora": "c43bbc2cd5099aee2f2ba9131f13e093e5db43e852ed5174a1496621cfed3d56",
}
