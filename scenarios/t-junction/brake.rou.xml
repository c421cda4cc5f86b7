<?xml version="1.0" encoding="UTF-8"?>
<!-- The T-junction with a lead car ahead of cav1 on the main road (t-junction-brake.yaml brakes it hard, three times). -->
<routes>
    <vehicle id="lead" type="car" depart="0.00" departSpeed="max">
        <route edges="W2J J2E"/>
    </vehicle>
    <vehicle id="cav1" type="cav" depart="2.50" departSpeed="max">
        <route edges="W2J J2E"/>
    </vehicle>
    <vehicle id="cav2" type="cav" depart="2.00" departSpeed="max">
        <route edges="S2J J2W"/>
    </vehicle>
</routes>
