<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <vehicle id="cav1" type="cav" depart="0.00" departSpeed="max">
        <route edges="W2R RW2RS RS2RE R2E"/>
    </vehicle>
    <vehicle id="cav2" type="cav" depart="2.00" departSpeed="max">
        <route edges="N2R RN2RW RW2RS R2S"/>
    </vehicle>
</routes>
