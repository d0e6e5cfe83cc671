"""The wheel test protocol: loading, free rolling, slip sweeps and steady slip of a tire on its axle,
expanded into rigid-body drives of the axle (``expand``) and recorded as the wheel force channels
(``program``); docs/tire_on_snow.md."""
