<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T11:19:22.371879+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/main/scenarios/t-junction/t-junction.nod.xml"/>
        <edge-files value="/work/main/scenarios/t-junction/t-junction.edg.xml"/>
    </input>

    <output>
        <output-file value="/work/main/scenarios/t-junction/t-junction.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
        <junctions.corner-detail value="5"/>
    </junctions>

    <pedestrian>
        <sidewalks.guess value="true"/>
    </pedestrian>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-200.00,-200.00,200.00,0.00" origBoundary="-200.00,-200.00,200.00,0.00" projParameter="!"/>

    <edge id=":J_0" function="internal">
        <lane id=":J_0_0" index="0" disallow="pedestrian" speed="13.89" length="14.40" shape="7.20,1.60 -7.20,1.60"/>
    </edge>
    <edge id=":J_1" function="internal">
        <lane id=":J_1_0" index="0" disallow="pedestrian" speed="8.00" length="4.07" shape="7.20,1.60 3.35,1.05 3.20,0.96"/>
    </edge>
    <edge id=":J_6" function="internal">
        <lane id=":J_6_0" index="0" disallow="pedestrian" speed="8.00" length="10.13" shape="3.20,0.96 0.60,-0.60 -1.05,-3.35 -1.60,-7.20"/>
    </edge>
    <edge id=":J_2" function="internal">
        <lane id=":J_2_0" index="0" disallow="pedestrian" speed="6.51" length="9.03" shape="1.60,-7.20 1.95,-4.75 3.00,-3.00 4.75,-1.95 7.20,-1.60"/>
    </edge>
    <edge id=":J_3" function="internal">
        <lane id=":J_3_0" index="0" disallow="pedestrian" speed="8.00" length="14.19" shape="1.60,-7.20 1.05,-3.35 -0.60,-0.60 -3.35,1.05 -7.20,1.60"/>
    </edge>
    <edge id=":J_4" function="internal">
        <lane id=":J_4_0" index="0" disallow="pedestrian" speed="6.51" length="9.03" shape="-7.20,-1.60 -4.75,-1.95 -3.00,-3.00 -1.95,-4.75 -1.60,-7.20"/>
    </edge>
    <edge id=":J_5" function="internal">
        <lane id=":J_5_0" index="0" disallow="pedestrian" speed="13.89" length="14.40" shape="-7.20,-1.60 7.20,-1.60"/>
    </edge>

    <edge id="E2J" from="E" to="J" priority="2">
        <lane id="E2J_0" index="0" allow="pedestrian" speed="13.89" length="192.80" width="2.00" shape="200.00,4.20 7.20,4.20"/>
        <lane id="E2J_1" index="1" disallow="pedestrian" speed="13.89" length="192.80" shape="200.00,1.60 7.20,1.60"/>
    </edge>
    <edge id="J2E" from="J" to="E" priority="2">
        <lane id="J2E_0" index="0" allow="pedestrian" speed="13.89" length="192.80" width="2.00" shape="7.20,-4.20 200.00,-4.20"/>
        <lane id="J2E_1" index="1" disallow="pedestrian" speed="13.89" length="192.80" shape="7.20,-1.60 200.00,-1.60"/>
    </edge>
    <edge id="J2S" from="J" to="S" priority="1">
        <lane id="J2S_0" index="0" allow="pedestrian" speed="11.11" length="192.80" width="2.00" shape="-4.20,-7.20 -4.20,-200.00"/>
        <lane id="J2S_1" index="1" disallow="pedestrian" speed="11.11" length="192.80" shape="-1.60,-7.20 -1.60,-200.00"/>
    </edge>
    <edge id="J2W" from="J" to="W" priority="2">
        <lane id="J2W_0" index="0" allow="pedestrian" speed="13.89" length="192.80" width="2.00" shape="-7.20,4.20 -200.00,4.20"/>
        <lane id="J2W_1" index="1" disallow="pedestrian" speed="13.89" length="192.80" shape="-7.20,1.60 -200.00,1.60"/>
    </edge>
    <edge id="S2J" from="S" to="J" priority="1">
        <lane id="S2J_0" index="0" allow="pedestrian" speed="11.11" length="192.80" width="2.00" shape="4.20,-200.00 4.20,-7.20"/>
        <lane id="S2J_1" index="1" disallow="pedestrian" speed="11.11" length="192.80" shape="1.60,-200.00 1.60,-7.20"/>
    </edge>
    <edge id="W2J" from="W" to="J" priority="2">
        <lane id="W2J_0" index="0" allow="pedestrian" speed="13.89" length="192.80" width="2.00" shape="-200.00,-4.20 -7.20,-4.20"/>
        <lane id="W2J_1" index="1" disallow="pedestrian" speed="13.89" length="192.80" shape="-200.00,-1.60 -7.20,-1.60"/>
    </edge>

    <junction id="E" type="dead_end" x="200.00" y="0.00" incLanes="J2E_0 J2E_1" intLanes="" shape="200.00,0.00 200.00,-5.20 200.00,0.00"/>
    <junction id="J" type="priority" x="0.00" y="0.00" incLanes="E2J_0 E2J_1 S2J_0 S2J_1 W2J_0 W2J_1" intLanes=":J_0_0 :J_6_0 :J_2_0 :J_3_0 :J_4_0 :J_5_0" shape="7.20,5.20 7.20,-5.20 6.09,-5.42 5.70,-5.70 5.42,-6.09 5.26,-6.59 5.20,-7.20 -5.20,-7.20 -5.42,-6.09 -5.70,-5.70 -6.09,-5.42 -6.59,-5.26 -7.20,-5.20 -7.20,5.20">
        <request index="0" response="000000" foes="001000" cont="0"/>
        <request index="1" response="110000" foes="111000" cont="1"/>
        <request index="2" response="100000" foes="100000" cont="0"/>
        <request index="3" response="100011" foes="100011" cont="0"/>
        <request index="4" response="000000" foes="000010" cont="0"/>
        <request index="5" response="000000" foes="001110" cont="0"/>
    </junction>
    <junction id="S" type="dead_end" x="0.00" y="-200.00" incLanes="J2S_0 J2S_1" intLanes="" shape="0.00,-200.00 -5.20,-200.00 0.00,-200.00"/>
    <junction id="W" type="dead_end" x="-200.00" y="0.00" incLanes="J2W_0 J2W_1" intLanes="" shape="-200.00,0.00 -200.00,5.20 -200.00,0.00"/>

    <junction id=":J_6_0" type="internal" x="3.20" y="0.96" incLanes=":J_1_0 W2J_1" intLanes=":J_3_0 :J_4_0 :J_5_0"/>

    <connection from="E2J" to="J2W" fromLane="1" toLane="1" via=":J_0_0" dir="s" state="M"/>
    <connection from="E2J" to="J2S" fromLane="1" toLane="1" via=":J_1_0" dir="l" state="m"/>
    <connection from="S2J" to="J2E" fromLane="1" toLane="1" via=":J_2_0" dir="r" state="m"/>
    <connection from="S2J" to="J2W" fromLane="1" toLane="1" via=":J_3_0" dir="l" state="m"/>
    <connection from="W2J" to="J2S" fromLane="1" toLane="1" via=":J_4_0" dir="r" state="M"/>
    <connection from="W2J" to="J2E" fromLane="1" toLane="1" via=":J_5_0" dir="s" state="M"/>

    <connection from=":J_0" to="J2W" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":J_1" to="J2S" fromLane="0" toLane="1" via=":J_6_0" dir="l" state="m"/>
    <connection from=":J_6" to="J2S" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J_2" to="J2E" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":J_3" to="J2W" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":J_4" to="J2S" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":J_5" to="J2E" fromLane="0" toLane="1" dir="s" state="M"/>

</net>
