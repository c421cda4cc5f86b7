<?xml version="1.0" encoding="UTF-8"?>
<!-- The connected vehicles: each crosses the junction. Background traffic comes from `demand`. -->
<routes>
    <vehicle id="cav1" type="cav" depart="0.00" departLane="best" departSpeed="max">
        <route edges="W2C C2E"/>
    </vehicle>
    <vehicle id="cav2" type="cav" depart="1.00" departLane="best" departSpeed="max">
        <route edges="S2C C2N"/>
    </vehicle>
    <vehicle id="cav3" type="cav" depart="3.00" departLane="best" departSpeed="max">
        <route edges="E2C C2S"/>
    </vehicle>
</routes>
