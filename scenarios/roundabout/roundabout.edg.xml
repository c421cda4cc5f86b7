<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <edge id="RE2RN" from="RE" to="RN" numLanes="1" speed="8.33" priority="3" shape="20.00,0.00 19.62,3.90 18.48,7.65 16.63,11.11 14.14,14.14 11.11,16.63 7.65,18.48 3.90,19.62 0.00,20.00"/>
    <edge id="RN2RW" from="RN" to="RW" numLanes="1" speed="8.33" priority="3" shape="0.00,20.00 -3.90,19.62 -7.65,18.48 -11.11,16.63 -14.14,14.14 -16.63,11.11 -18.48,7.65 -19.62,3.90 -20.00,0.00"/>
    <edge id="RW2RS" from="RW" to="RS" numLanes="1" speed="8.33" priority="3" shape="-20.00,0.00 -19.62,-3.90 -18.48,-7.65 -16.63,-11.11 -14.14,-14.14 -11.11,-16.63 -7.65,-18.48 -3.90,-19.62 -0.00,-20.00"/>
    <edge id="RS2RE" from="RS" to="RE" numLanes="1" speed="8.33" priority="3" shape="-0.00,-20.00 3.90,-19.62 7.65,-18.48 11.11,-16.63 14.14,-14.14 16.63,-11.11 18.48,-7.65 19.62,-3.90 20.00,-0.00"/>
    <edge id="E2R" from="E" to="RE" numLanes="1" speed="13.89" priority="1"/>
    <edge id="R2E" from="RE" to="E" numLanes="1" speed="13.89" priority="1"/>
    <edge id="N2R" from="N" to="RN" numLanes="1" speed="13.89" priority="1"/>
    <edge id="R2N" from="RN" to="N" numLanes="1" speed="13.89" priority="1"/>
    <edge id="W2R" from="W" to="RW" numLanes="1" speed="13.89" priority="1"/>
    <edge id="R2W" from="RW" to="W" numLanes="1" speed="13.89" priority="1"/>
    <edge id="S2R" from="S" to="RS" numLanes="1" speed="13.89" priority="1"/>
    <edge id="R2S" from="RS" to="S" numLanes="1" speed="13.89" priority="1"/>
</edges>
