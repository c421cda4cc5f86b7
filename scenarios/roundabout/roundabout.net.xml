<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T11:19:22.476880+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/main/scenarios/roundabout/roundabout.nod.xml"/>
        <edge-files value="/work/main/scenarios/roundabout/roundabout.edg.xml"/>
    </input>

    <output>
        <output-file value="/work/main/scenarios/roundabout/roundabout.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
        <roundabouts.guess value="true"/>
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

    <location netOffset="0.00,0.00" convBoundary="-200.00,-200.00,200.00,200.00" origBoundary="-200.00,-200.00,200.00,200.00" projParameter="!"/>

    <edge id=":RE_0" function="internal">
        <lane id=":RE_0_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="26.29,1.60 24.32,1.90 22.70,2.80 21.44,4.30 20.53,6.40"/>
    </edge>
    <edge id=":RE_1" function="internal">
        <lane id=":RE_1_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="20.53,-6.40 21.44,-4.30 22.70,-2.80 24.32,-1.90 26.29,-1.60"/>
    </edge>
    <edge id=":RE_2" function="internal">
        <lane id=":RE_2_0" index="0" disallow="pedestrian" speed="8.33" length="13.13" shape="20.53,-6.40 21.58,-2.68 21.93,-0.00 21.58,2.68 20.53,6.40"/>
    </edge>
    <edge id=":RN_0" function="internal">
        <lane id=":RN_0_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="-1.60,26.29 -1.90,24.32 -2.80,22.70 -4.30,21.44 -6.40,20.53"/>
    </edge>
    <edge id=":RN_1" function="internal">
        <lane id=":RN_1_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="6.40,20.53 4.30,21.44 2.80,22.70 1.90,24.32 1.60,26.29"/>
    </edge>
    <edge id=":RN_2" function="internal">
        <lane id=":RN_2_0" index="0" disallow="pedestrian" speed="8.33" length="13.13" shape="6.40,20.53 2.68,21.58 0.00,21.93 -2.68,21.58 -6.40,20.53"/>
    </edge>
    <edge id=":RS_0" function="internal">
        <lane id=":RS_0_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="1.60,-26.29 1.90,-24.32 2.80,-22.70 4.30,-21.44 6.40,-20.53"/>
    </edge>
    <edge id=":RS_1" function="internal">
        <lane id=":RS_1_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="-6.40,-20.53 -4.30,-21.44 -2.80,-22.70 -1.90,-24.32 -1.60,-26.29"/>
    </edge>
    <edge id=":RS_2" function="internal">
        <lane id=":RS_2_0" index="0" disallow="pedestrian" speed="8.33" length="13.13" shape="-6.40,-20.53 -2.68,-21.58 -0.00,-21.93 2.68,-21.58 6.40,-20.53"/>
    </edge>
    <edge id=":RW_0" function="internal">
        <lane id=":RW_0_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="-20.53,6.40 -21.44,4.30 -22.70,2.80 -24.32,1.90 -26.29,1.60"/>
    </edge>
    <edge id=":RW_1" function="internal">
        <lane id=":RW_1_0" index="0" disallow="pedestrian" speed="8.33" length="13.13" shape="-20.53,6.40 -21.58,2.68 -21.93,0.00 -21.58,-2.68 -20.53,-6.40"/>
    </edge>
    <edge id=":RW_2" function="internal">
        <lane id=":RW_2_0" index="0" disallow="pedestrian" speed="6.95" length="8.09" shape="-26.29,-1.60 -24.32,-1.90 -22.70,-2.80 -21.44,-4.30 -20.53,-6.40"/>
    </edge>

    <edge id="E2R" from="E" to="RE" priority="1">
        <lane id="E2R_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="200.00,4.20 26.29,4.20"/>
        <lane id="E2R_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="200.00,1.60 26.29,1.60"/>
    </edge>
    <edge id="N2R" from="N" to="RN" priority="1">
        <lane id="N2R_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="-4.20,200.00 -4.20,26.29"/>
        <lane id="N2R_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="-1.60,200.00 -1.60,26.29"/>
    </edge>
    <edge id="R2E" from="RE" to="E" priority="1">
        <lane id="R2E_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="26.29,-4.20 200.00,-4.20"/>
        <lane id="R2E_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="26.29,-1.60 200.00,-1.60"/>
    </edge>
    <edge id="R2N" from="RN" to="N" priority="1">
        <lane id="R2N_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="4.20,26.29 4.20,200.00"/>
        <lane id="R2N_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="1.60,26.29 1.60,200.00"/>
    </edge>
    <edge id="R2S" from="RS" to="S" priority="1">
        <lane id="R2S_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="-4.20,-26.29 -4.20,-200.00"/>
        <lane id="R2S_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="-1.60,-26.29 -1.60,-200.00"/>
    </edge>
    <edge id="R2W" from="RW" to="W" priority="1">
        <lane id="R2W_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="-26.29,4.20 -200.00,4.20"/>
        <lane id="R2W_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="-26.29,1.60 -200.00,1.60"/>
    </edge>
    <edge id="RE2RN" from="RE" to="RN" priority="3" shape="20.00,0.00 19.62,3.90 18.48,7.65 16.63,11.11 14.14,14.14 11.11,16.63 7.65,18.48 3.90,19.62 0.00,20.00">
        <lane id="RE2RN_0" index="0" allow="pedestrian" speed="8.33" length="22.65" width="2.00" shape="23.17,6.66 22.38,9.27 20.14,13.46 17.12,17.12 13.46,20.14 9.27,22.38 6.66,23.17"/>
        <lane id="RE2RN_1" index="1" disallow="pedestrian" speed="8.33" length="22.65" shape="20.53,6.40 19.97,8.27 17.97,12.00 15.28,15.28 12.00,17.97 8.27,19.97 6.40,20.53"/>
    </edge>
    <edge id="RN2RW" from="RN" to="RW" priority="3" shape="0.00,20.00 -3.90,19.62 -7.65,18.48 -11.11,16.63 -14.14,14.14 -16.63,11.11 -18.48,7.65 -19.62,3.90 -20.00,0.00">
        <lane id="RN2RW_0" index="0" allow="pedestrian" speed="8.33" length="22.65" width="2.00" shape="-6.66,23.17 -9.27,22.38 -13.46,20.14 -17.12,17.12 -20.14,13.46 -22.38,9.27 -23.17,6.66"/>
        <lane id="RN2RW_1" index="1" disallow="pedestrian" speed="8.33" length="22.65" shape="-6.40,20.53 -8.27,19.97 -12.00,17.97 -15.28,15.28 -17.97,12.00 -19.97,8.27 -20.53,6.40"/>
    </edge>
    <edge id="RS2RE" from="RS" to="RE" priority="3" shape="0.00,-20.00 3.90,-19.62 7.65,-18.48 11.11,-16.63 14.14,-14.14 16.63,-11.11 18.48,-7.65 19.62,-3.90 20.00,0.00">
        <lane id="RS2RE_0" index="0" allow="pedestrian" speed="8.33" length="22.65" width="2.00" shape="6.66,-23.17 9.27,-22.38 13.46,-20.14 17.12,-17.12 20.14,-13.46 22.38,-9.27 23.17,-6.66"/>
        <lane id="RS2RE_1" index="1" disallow="pedestrian" speed="8.33" length="22.65" shape="6.40,-20.53 8.27,-19.97 12.00,-17.97 15.28,-15.28 17.97,-12.00 19.97,-8.27 20.53,-6.40"/>
    </edge>
    <edge id="RW2RS" from="RW" to="RS" priority="3" shape="-20.00,0.00 -19.62,-3.90 -18.48,-7.65 -16.63,-11.11 -14.14,-14.14 -11.11,-16.63 -7.65,-18.48 -3.90,-19.62 0.00,-20.00">
        <lane id="RW2RS_0" index="0" allow="pedestrian" speed="8.33" length="22.65" width="2.00" shape="-23.17,-6.66 -22.38,-9.27 -20.14,-13.46 -17.12,-17.12 -13.46,-20.14 -9.27,-22.38 -6.66,-23.17"/>
        <lane id="RW2RS_1" index="1" disallow="pedestrian" speed="8.33" length="22.65" shape="-20.53,-6.40 -19.97,-8.27 -17.97,-12.00 -15.28,-15.28 -12.00,-17.97 -8.27,-19.97 -6.40,-20.53"/>
    </edge>
    <edge id="S2R" from="S" to="RS" priority="1">
        <lane id="S2R_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="4.20,-200.00 4.20,-26.29"/>
        <lane id="S2R_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="1.60,-200.00 1.60,-26.29"/>
    </edge>
    <edge id="W2R" from="W" to="RW" priority="1">
        <lane id="W2R_0" index="0" allow="pedestrian" speed="13.89" length="173.71" width="2.00" shape="-200.00,-4.20 -26.29,-4.20"/>
        <lane id="W2R_1" index="1" disallow="pedestrian" speed="13.89" length="173.71" shape="-200.00,-1.60 -26.29,-1.60"/>
    </edge>

    <junction id="E" type="dead_end" x="200.00" y="0.00" incLanes="R2E_0 R2E_1" intLanes="" shape="200.00,0.00 200.00,-5.20 200.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="200.00" incLanes="R2N_0 R2N_1" intLanes="" shape="0.00,200.00 5.20,200.00 0.00,200.00"/>
    <junction id="RE" type="priority" x="20.00" y="0.00" incLanes="E2R_0 E2R_1 RS2RE_0 RS2RE_1" intLanes=":RE_0_0 :RE_1_0 :RE_2_0" shape="26.29,5.20 26.29,-5.20 25.33,-5.37 24.95,-5.59 24.63,-5.89 24.38,-6.28 24.19,-6.76 18.91,-6.23 19.67,-3.65 20.12,-1.68 20.27,0.00 20.12,1.68 19.67,3.65 18.91,6.23 24.19,6.76 24.63,5.89 24.95,5.59 25.33,5.37 25.78,5.24">
        <request index="0" response="100" foes="100" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="001" cont="0"/>
    </junction>
    <junction id="RN" type="priority" x="0.00" y="20.00" incLanes="N2R_0 N2R_1 RE2RN_0 RE2RN_1" intLanes=":RN_0_0 :RN_1_0 :RN_2_0" shape="-5.20,26.29 5.20,26.29 5.37,25.33 5.59,24.95 5.89,24.63 6.28,24.38 6.76,24.19 6.23,18.91 3.65,19.67 1.68,20.12 -0.00,20.27 -1.68,20.12 -3.65,19.67 -6.23,18.91 -6.76,24.19 -5.89,24.63 -5.59,24.95 -5.37,25.33 -5.24,25.78">
        <request index="0" response="100" foes="100" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="001" cont="0"/>
    </junction>
    <junction id="RS" type="priority" x="0.00" y="-20.00" incLanes="S2R_0 S2R_1 RW2RS_0 RW2RS_1" intLanes=":RS_0_0 :RS_1_0 :RS_2_0" shape="6.23,-18.91 6.76,-24.19 5.89,-24.63 5.59,-24.95 5.37,-25.33 5.24,-25.78 5.20,-26.29 -5.20,-26.29 -5.37,-25.33 -5.59,-24.95 -5.89,-24.63 -6.28,-24.38 -6.76,-24.19 -6.23,-18.91 -3.65,-19.67 -1.68,-20.12 0.00,-20.27 1.68,-20.12 3.65,-19.67">
        <request index="0" response="100" foes="100" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="001" cont="0"/>
    </junction>
    <junction id="RW" type="priority" x="-20.00" y="0.00" incLanes="RN2RW_0 RN2RW_1 W2R_0 W2R_1" intLanes=":RW_0_0 :RW_1_0 :RW_2_0" shape="-24.19,6.76 -18.91,6.23 -19.67,3.65 -20.12,1.68 -20.27,-0.00 -20.12,-1.68 -19.67,-3.65 -18.91,-6.23 -24.19,-6.76 -24.63,-5.89 -24.95,-5.59 -25.33,-5.37 -25.78,-5.24 -26.29,-5.20 -26.29,5.20 -25.33,5.37 -24.95,5.59 -24.63,5.89 -24.38,6.28">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="100" cont="0"/>
        <request index="2" response="010" foes="010" cont="0"/>
    </junction>
    <junction id="S" type="dead_end" x="0.00" y="-200.00" incLanes="R2S_0 R2S_1" intLanes="" shape="0.00,-200.00 -5.20,-200.00 0.00,-200.00"/>
    <junction id="W" type="dead_end" x="-200.00" y="0.00" incLanes="R2W_0 R2W_1" intLanes="" shape="-200.00,0.00 -200.00,5.20 -200.00,0.00"/>

    <connection from="E2R" to="RE2RN" fromLane="1" toLane="1" via=":RE_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="N2R" to="RN2RW" fromLane="1" toLane="1" via=":RN_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="RE2RN" to="R2N" fromLane="1" toLane="1" via=":RN_1_0" dir="r" state="M"/>
    <connection from="RE2RN" to="RN2RW" fromLane="1" toLane="1" via=":RN_2_0" dir="s" state="M"/>
    <connection from="RN2RW" to="R2W" fromLane="1" toLane="1" via=":RW_0_0" dir="r" state="M"/>
    <connection from="RN2RW" to="RW2RS" fromLane="1" toLane="1" via=":RW_1_0" dir="s" state="M"/>
    <connection from="RS2RE" to="R2E" fromLane="1" toLane="1" via=":RE_1_0" dir="r" state="M"/>
    <connection from="RS2RE" to="RE2RN" fromLane="1" toLane="1" via=":RE_2_0" dir="s" state="M"/>
    <connection from="RW2RS" to="R2S" fromLane="1" toLane="1" via=":RS_1_0" dir="r" state="M"/>
    <connection from="RW2RS" to="RS2RE" fromLane="1" toLane="1" via=":RS_2_0" dir="s" state="M"/>
    <connection from="S2R" to="RS2RE" fromLane="1" toLane="1" via=":RS_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="W2R" to="RW2RS" fromLane="1" toLane="1" via=":RW_2_0" dir="r" state="m" visibility="9.00"/>

    <connection from=":RE_0" to="RE2RN" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RE_1" to="R2E" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RE_2" to="RE2RN" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":RN_0" to="RN2RW" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RN_1" to="R2N" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RN_2" to="RN2RW" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":RS_0" to="RS2RE" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RS_1" to="R2S" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RS_2" to="RS2RE" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":RW_0" to="R2W" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":RW_1" to="RW2RS" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":RW_2" to="RW2RS" fromLane="0" toLane="1" dir="r" state="M"/>

    <roundabout nodes="RE RN RS RW" edges="RE2RN RN2RW RS2RE RW2RS"/>

</net>
