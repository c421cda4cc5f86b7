<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 11:55:05.844435 by Eclipse SUMO randomTrips.py v1.28.0
<configuration>
    <net-file value="scenarios/t-junction/t-junction.net.xml"/>
    <additional-files value="scenarios/common/vtypes.add.xml"/>
    <output-trip-file value="/tmp/tacood-t-junction-16733/demand.rou.xml"/>
    <prefix value="bg"/>
    <trip-attributes value="type=&quot;mix&quot;"/>
    <fringe-factor value="10"/>
    <seed value="11"/>
    <end value="7.0"/>
    <period value="2.5"/>
</configuration>
-->

<!-- generated on 2026-12-13T11:55:05.829327+00:00 by Eclipse SUMO duarouter 1.28.0
<duarouterConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/duarouterConfiguration.xsd">

    <input>
        <net-file value="scenarios/t-junction/t-junction.net.xml"/>
        <additional-files value="scenarios/common/vtypes.add.xml"/>
        <route-files value="/tmp/tacood-t-junction-16733/demand.rou.xml"/>
    </input>

    <output>
        <output-file value="routes.rou.xml"/>
        <alternatives-output value="NUL"/>
    </output>

    <report>
        <no-warnings value="true"/>
        <ignore-errors value="true"/>
        <no-step-log value="true"/>
    </report>

</duarouterConfiguration>
-->

<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">
    <vType id="van" length="5.20" probability="0.15" vClass="delivery" guiShape="delivery" width="2.00" height="2.30"/>
    <vehicle id="bg0" type="van" depart="0.00">
        <route edges="W2J J2S"/>
    </vehicle>
    <vType id="car" length="4.50" probability="0.75" vClass="passenger" guiShape="passenger" width="1.80" height="1.50"/>
    <vehicle id="bg1" type="car" depart="2.50">
        <route edges="E2J J2S"/>
    </vehicle>
    <vehicle id="bg2" type="car" depart="5.00">
        <route edges="S2J J2W"/>
    </vehicle>
</routes>
