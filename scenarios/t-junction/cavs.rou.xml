<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <vehicle id="cav1" type="cav" depart="0.00" departSpeed="max">
        <route edges="W2J J2E"/>
    </vehicle>
    <vehicle id="cav2" type="cav" depart="2.00" departSpeed="max">
        <route edges="S2J J2W"/>
    </vehicle>
</routes>
