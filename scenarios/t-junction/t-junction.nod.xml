<?xml version="1.0" encoding="UTF-8"?>
<!-- T-junction: a priority main road west-east, a side road from the south (yield). -->
<nodes>
    <node id="J" x="0" y="0" type="priority"/>
    <node id="W" x="-200" y="0" type="priority"/>
    <node id="E" x="200" y="0" type="priority"/>
    <node id="S" x="0" y="-200" type="priority"/>
</nodes>
