<?xml version="1.0" encoding="UTF-8"?>
<!-- Single-lane roundabout, radius 20 m, four arms (built by scenarios/build-networks.sh). -->
<nodes>
    <node id="RE" x="20.00" y="0.00" type="priority"/>
    <node id="E" x="200.00" y="0.00" type="priority"/>
    <node id="RN" x="0.00" y="20.00" type="priority"/>
    <node id="N" x="0.00" y="200.00" type="priority"/>
    <node id="RW" x="-20.00" y="0.00" type="priority"/>
    <node id="W" x="-200.00" y="0.00" type="priority"/>
    <node id="RS" x="-0.00" y="-20.00" type="priority"/>
    <node id="S" x="-0.00" y="-200.00" type="priority"/>
</nodes>
