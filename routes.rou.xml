<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 12:08:04.242135 by Eclipse SUMO randomTrips.py v1.28.0
<configuration>
    <net-file value="/work/main/scenarios/intersection/intersection.net.xml"/>
    <output-trip-file value="/tmp/tacood-intersection-30977/demand.persons.xml"/>
    <persons value="True"/>
    <prefix value="bgped"/>
    <seed value="7"/>
    <max-distance value="150.0"/>
    <end value="11.35"/>
    <period value="6.0"/>
</configuration>
-->

<!-- generated on 2026-12-13T12:08:04.231760+00:00 by Eclipse SUMO duarouter 1.28.0
<duarouterConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/duarouterConfiguration.xsd">

    <input>
        <net-file value="/work/main/scenarios/intersection/intersection.net.xml"/>
        <route-files value="/tmp/tacood-intersection-30977/demand.persons.xml"/>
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
    <person id="bgped0" depart="0.00">
        <walk edges="C2S C2N"/>
    </person>
    <person id="bgped1" depart="6.00">
        <walk edges="C2E C2W"/>
    </person>
</routes>
