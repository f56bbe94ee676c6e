"""SHA-256 of each built-in system's shipped design results (``hsmc/design/cards/NAME.json``),
written by ``python -m hsmc.design.shipped --write``: a file whose bytes differ is not used."""

PINS = {
    "acrobot": "d0440c57bd6741848034be7640167b2a17a2c298dbc0d6672fa555abc10d0171",
    "cart-pole": "850673b3afeac1113ba9bc9485c0d02b4fd7c50f9e0202e0d506d3153ac9d5ff",
    "crane": "e3010d73a2d60679dbc0369851b357202e665a36c1ba2e751a42339a52676da7",
    "furuta": "f115ff7c8da984da49c9378ddfc504b5eb69cf43347c4c36cce3b94f50c63b22",
    "inertia-wheel": "a141cc76058e2905330c61261e56e0a71d61637cabd9dae37e18c74d87e0a53e",
    "pendubot": "01ddb5d32ad1334966b334bbcfd5aa6623b6bf88a916aa84e11df2acbf160ff7",
    "quadrotor-stand": "23e5cd41d125e0d6594616acd939304849c24fd532337f72ca0e970708ce50ab",
    "tora": "ce0e6d22d5f803c5f0beb1564472bf5486236a07848ba6faadced5b4f49d3275",
}
