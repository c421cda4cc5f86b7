<?xml version="1.0" encoding="UTF-8"?>
<!-- Signalised 4-way intersection: centre C, arms 200 m long. -->
<nodes>
    <node id="C" x="0" y="0" type="traffic_light"/>
    <node id="W" x="-200" y="0" type="priority"/>
    <node id="E" x="200" y="0" type="priority"/>
    <node id="S" x="0" y="-200" type="priority"/>
    <node id="N" x="0" y="200" type="priority"/>
</nodes>
