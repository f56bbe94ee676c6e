"""SHA-256 of each built-in system's shipped design results (``hsmc/design/cards/NAME.json``),
written by ``python -m hsmc.design.shipped --write``: a file whose bytes differ is not used."""

PINS = {
    "acrobot": "4e41eb1b3c26b3b570dbbaa65ed1cf2983d4e03877915c33f59225b9f15bdebe",
    "cart-pole": "26568840293c4be09739c6085eb9dc456fcacb3d866c263dd055a53750db21fb",
    "crane": "aebc3d14632cd38333b4a30606c23f12abadbbd618da7383f1646ddfab9fe248",
    "furuta": "cded2aa5896a8f35fc500b481e262ec15bab4f8b2672892efb5c4e17d31278a3",
    "inertia-wheel": "0b4105ac909483976b870cfc469eee19843d3152e8d9e2246b78b6dea7a9e2b8",
    "pendubot": "046db280a1cf5cac0bae147091855c34760f1c4ecab932aff3c28074e220c3f3",
    "quadrotor-stand": "3817edf9a7829b41d1adc61ee6caaccfd9b4433179ba6c310827662cb97c9601",
    "tora": "7ccd601ef428f4e41c9c60bb87761a3ffee44c007bd2730fde11e39997ce0b82",
}
