"""drill_sim_opcua: a real asyncua client in this process, the bridge and the node in theirs (docs/opcua.md).
O1 discovery by SPARQL (no node id written in the test) and values equal to the node's bag; O2 the ADCS sequence;
O3 the watchdog; O4 measurements read-only; O5 NaN and out-of-range set-points refused and counted."""
from __future__ import annotations

import asyncio
import json
import math
import time

import numpy as np
import pytest
from asyncua import Client as UaClient, ua
from diagnostic_msgs.msg import DiagnosticArray
from helpers import tool
from ros_helpers import Bridge, Client, NodeProcess

from drill_sim.bags.simulation_bag import read_samples
from drill_sim.live.manifest import DICTIONARIES, MEASUREMENTS

pytestmark = pytest.mark.live  # real-time ROS processes: alone on the machine (conftest.py)


RIG = ("hoist.model:=drawworks", "pumps.model:=hydraulics", "surface.flow_rate:=2000.0", "hoist.controller:=wob")
PREFIX = "PREFIX ddhub: <http://ddhub.no/>\n"


async def connected(port: int, client: UaClient | None = None) -> UaClient:
    """A client connected to the bridge once it is up: a plain one, or ``client`` as given (its security set)."""
    client = client or UaClient(f"opc.tcp://127.0.0.1:{port}/", timeout=10)
    for _ in range(100):
        try:
            await client.connect()
            return client
        except (OSError, asyncio.TimeoutError):
            await asyncio.sleep(0.2)
    raise AssertionError("the bridge did not come up")


async def resolve(client: UaClient, sparql: str) -> list:
    """The blackboard's ResolveQuery, found by browsing: Objects/DDHubServer at the dictionaries' index; the
    QueryResult's rows, each the NodeIdentifier of its first column."""
    index = await client.get_namespace_index(DICTIONARIES)
    hub = await client.nodes.objects.get_child([f"{index}:DDHubServer"])
    answer = json.loads(await hub.call_method(f"{index}:ResolveQuery", ua.Variant([sparql], ua.VariantType.String)))
    return [row["Items"][0] for row in answer["Results"]]


async def node_of(client: UaClient, row: dict):
    return client.get_node(ua.NodeId(row["ID"], await client.get_namespace_index(row["NameSpace"])))


class EverySample:
    """A subscription's handler that keeps each variable's notified values in order."""

    def __init__(self) -> None:
        self.topics: dict[int, str] = {}
        self.values: dict[str, list[float]] = {}
        self.waiting: list[tuple[str, str]] = []  # (topic, status) of a notification before the first read-out
        self.bad: list[tuple[str, str]] = []      # and after one

    def datachange_notification(self, node, value, data) -> None:
        """A good value is a read-out; before the first, a variable says BadWaitingForInitialData (kept apart:
        ``waiting``), and never after one (``bad``)."""
        topic, status = self.topics[data.monitored_item.ClientHandle], data.monitored_item.Value.StatusCode
        if status.is_good():
            self.values.setdefault(topic, []).append(value)
        else:
            (self.bad if topic in self.values else self.waiting).append((topic, status.name))

    async def watch(self, subscription, variables: dict[str, object]) -> None:
        """Each variable with OPC UA's StatusValueTimestamp trigger (a notification for every write, a value equal
        to the last one too) and a queue of 10 at a 100 ms publishing interval."""
        requests = []
        for handle, (topic, variable) in enumerate(variables.items(), start=1000):
            self.topics[handle] = topic
            parameters = ua.MonitoringParameters(ClientHandle=handle, SamplingInterval=0.0, QueueSize=10,
                                                 DiscardOldest=True, Filter=ua.DataChangeFilter(
                                                     Trigger=ua.DataChangeTrigger.StatusValueTimestamp))
            requests.append(ua.MonitoredItemCreateRequest(ItemToMonitor=ua.ReadValueId(
                NodeId=variable.nodeid, AttributeId=ua.AttributeIds.Value),
                MonitoringMode=ua.MonitoringMode.Reporting, RequestedParameters=parameters))
        results = await subscription.create_monitored_items(requests)
        assert all(isinstance(result, int) for result in results), results


def a_run_of(got: list[float], made: np.ndarray) -> bool:
    """Whether the values a client was notified of are consecutive read-outs of the node's, none missing."""
    starts = np.flatnonzero(made == got[0])
    return any(np.array_equal(made[start:start + len(got)], got) for start in starts)


def test_a_client_finds_every_measurement_by_sparql_reads_the_bags_values_and_cannot_write_them(tmp_path):
    bag = tmp_path / "bag"
    node = NodeProcess(tmp_path, *RIG, "sim.real_time_factor:=2.0", f"record.path:={bag}")
    bridge = Bridge(tmp_path)
    watcher = Client("opcua_watch")
    bridge_status = []
    watcher.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: bridge_status.extend(
        s for s in m.status if s.name == "drill_sim: opcua bridge"), 10)
    read: dict[str, float] = {}
    notified = EverySample()

    async def session() -> None:
        client = await connected(bridge.port)
        try:
            assert await client.get_namespace_index(DICTIONARIES) == 2
            variables = {}
            for signal in MEASUREMENTS:
                if signal.topic.name.startswith("measured/"):
                    [row] = await resolve(client, PREFIX + "SELECT ?s WHERE { ?dp a ddhub:Measurement ; a ddhub:"
                                          f"{signal.dwis_class} ; ddhub:HasDynamicValue ?s . }}")
                    variables[signal.topic.name] = await node_of(client, row)
            await notified.watch(await client.create_subscription(100, notified), variables)
            await asyncio.sleep(4.0)  # values flowing
            for signal in MEASUREMENTS:
                rows = await resolve(client, PREFIX + "SELECT ?signal WHERE { ?dp a ddhub:Measurement ; a ddhub:"
                                     f"{signal.dwis_class} ; ddhub:HasDynamicValue ?signal . }}")
                assert len(rows) == 1, (signal.dwis_class, rows)
                variable = await node_of(client, rows[0])
                value = await variable.read_data_value()
                assert value.SourceTimestamp is not None
                read[signal.topic.name] = value.Value.Value
                validity = client.get_node(ua.NodeId(rows[0]["ID"] + "_validitySignal", variable.nodeid.NamespaceIndex))
                assert await validity.read_value() is True, signal.id
                with pytest.raises(ua.UaStatusCodeError, match="BadNotWritable"):  # O4
                    await variable.write_value(ua.Variant(1.0, ua.VariantType.Double))
            # O5: the set-points refuse NaN and an rpm over limits.max_rpm with BadOutOfRange
            [row] = await resolve(client, PREFIX + "SELECT ?s WHERE { ?dp a ddhub:SurfaceRPMSetPoint ; "
                                  "ddhub:IsSetPointRecommendationFor ddhub:RotationControlSystem ; ddhub:HasDynamicValue ?s . }")
            setpoint = await node_of(client, row)
            for bad in (math.nan, 1e6):
                with pytest.raises(ua.UaStatusCodeError, match="BadOutOfRange"):
                    await setpoint.write_value(ua.Variant(bad, ua.VariantType.Double))
            await setpoint.write_value(ua.Variant(12.566370614359172, ua.VariantType.Double))  # 120 rpm
            await asyncio.sleep(2.0)
        finally:
            await client.disconnect()

    try:
        asyncio.run(session())
        watcher.wait_for(lambda: bridge_status and {v.key: v.value for v in bridge_status[-1].values}.get(
            "rejected_writes") == "2", 10.0, "the bridge's count of refused writes")
    finally:
        watcher.close()
        codes = bridge.stop(), node.stop()  # both stopped whatever the first says
    assert codes == (0, 0), node.output
    recorded = read_samples(bag)
    factors = {signal.topic.name: signal.to_si for signal in MEASUREMENTS}
    for topic, value in read.items():
        if topic.startswith("measured/"):
            values = recorded.measured[topic][1] * factors[topic]
        else:
            field = {"bit/depth": "depth", "bit/rate_of_penetration": "rate_of_penetration", "hole/depth": "hole_depth",
                     "surface/flow_rate": "flow_rate"}[topic]
            values = recorded.rows[field]  # the reader's SI value: the topic's times the same factor
        assert np.any(values == value), (topic, value)
    # misses nothing: every read-out the node made while the client watched was notified, in order
    assert set(notified.values) == {topic for topic in factors if topic.startswith("measured/")}
    assert not notified.bad and {status for _, status in notified.waiting} <= {"BadWaitingForInitialData"}, notified
    for topic, got in notified.values.items():
        made = recorded.measured[topic][1] * factors[topic]
        # at least a second of read-outs (the 1 Hz flow-out sensor's: 3; a loaded run's client watched ~9 s)
        assert len(got) >= (3 if topic.endswith("flow_out") else 10) and a_run_of(got, made), (topic, len(got),
                                                                                                 got[:3])
    from drill_sim.bags.simulation_bag import read_run

    assert 120.0 in [s.value for s in read_run(bag).setpoints if s.kind == "rpm"]  # the set-point reached the rig


def test_the_adcs_sequence_and_a_watchdog_that_works(tmp_path):
    """O2: control of rotation requested and granted within 100 ms; the out-heartbeat advances; a speed without
    its acceleration limit is ignored, with one the drive ramps at that rate. O3: the client's heartbeat stops,
    the grant drops within MaxRefreshDelay + 100 ms and the drive ramps to 0 at its limit; the grant comes back
    only when asked for again. A second client is refused (BadUserAccessDenied) on the machine the first holds and
    granted one nobody holds; a reconnecting client is a new session and gets control back only by asking."""
    bag = tmp_path / "bag"
    node = NodeProcess(tmp_path, *RIG, "sim.real_time_factor:=1.0", f"record.path:={bag}")
    bridge = Bridge(tmp_path)
    timings: dict[str, float] = {}

    async def session() -> None:
        client = await connected(bridge.port)
        inputs = await client.get_namespace_index("http://ddhub.no/LowLevelInterfaceInSignals/Variables/")
        outputs = await client.get_namespace_index("http://ddhub.no/LowLevelInterfaceOutSignals/Variables/")

        def signal(index: int, prefix: str, name: str):
            return client.get_node(ua.NodeId(f"{prefix}.{name}", index))

        def inside(name):
            return signal(inputs, "LowLevelInterfaceInSignals", name)

        def outside(name):
            return signal(outputs, "LowLevelInterfaceOutSignals", name)

        async def heartbeat() -> None:
            beat = 0
            while True:
                if state["beating"]:
                    beat = (beat + 1) % 255
                    await inside("RotationHeartBeat").write_value(ua.Variant(beat, ua.VariantType.Int16))
                    timings["last beat"] = time.monotonic()
                await asyncio.sleep(0.1)

        try:
            await asyncio.sleep(3.0)
            await inside("MaxRefreshDelayRotationHeartbeat").write_value(ua.Variant(0.5, ua.VariantType.Double))
            beats = asyncio.create_task(heartbeat())
            await asyncio.sleep(0.3)
            asked = time.monotonic()
            await inside("RequestControlRotation").write_value(True)
            while not await outside("RotationControlGranted").read_value():
                await asyncio.sleep(0.01)
            timings["granted after"] = time.monotonic() - asked
            first = await outside("RotationHeartBeat").read_value()
            await asyncio.sleep(0.3)
            assert (await outside("RotationHeartBeat").read_value() - first) % 255 >= 4  # every 50 ms
            await inside("RequestedRotationSpeed").write_value(ua.Variant(3.0, ua.VariantType.Double))  # no limit
            await asyncio.sleep(1.0)
            assert await outside("ActualRotationSpeedSetPoint").read_value() == 0.0
            await inside("RequestedRotationAccelerationLimit").write_value(ua.Variant(4.0, ua.VariantType.Double))
            await inside("RequestedRotationSpeed").write_value(ua.Variant(4.0 * math.pi, ua.VariantType.Double))
            await asyncio.sleep(3.5)  # the ramp takes pi s
            state["beating"] = False
            while await outside("RotationControlGranted").read_value():
                await asyncio.sleep(0.01)
            timings["dropped after"] = time.monotonic() - timings["last beat"]
            await asyncio.sleep(3.5)  # the ramp down to the safe state takes pi s
            state["beating"] = True
            await asyncio.sleep(1.0)
            assert not await outside("RotationControlGranted").read_value()  # not without asking
            assert await inside("RequestControlRotation").read_value() is False
            await inside("RequestControlRotation").write_value(True)
            await asyncio.sleep(0.3)
            assert await outside("RotationControlGranted").read_value()
            # a second client: refused on the machine the first holds, granted one nobody holds
            other = await connected(bridge.port)
            try:
                for name, value in (("RequestControlRotation", True),
                                    ("RotationHeartBeat", ua.Variant(7, ua.VariantType.Int16)),
                                    ("RequestedRotationSpeed", 1.0)):
                    with pytest.raises(ua.uaerrors.BadUserAccessDenied):
                        await other.get_node(inside(name).nodeid).write_value(value)
                assert await outside("RotationControlGranted").read_value()
                # granted within the write; read at once: with no heartbeat the watchdog drops it after 1 s
                await other.get_node(inside("RequestControlCirculation").nodeid).write_value(True)
                assert await outside("CirculationControlGranted").read_value()
            finally:
                await other.disconnect()
            # the first reconnects: a new session, which gets control back only by asking (the old session's
            # grant goes with its heartbeat)
            beats.cancel()
            await client.disconnect()
            client = await connected(bridge.port)
            deadline = time.monotonic() + 30.0
            while await outside("RotationControlGranted").read_value():  # MaxRefreshDelay 0.5 s after the last beat
                assert time.monotonic() < deadline, "the old session's grant was not dropped"
                await asyncio.sleep(0.01)
            assert await inside("RequestControlRotation").read_value() is False
            await inside("RequestControlRotation").write_value(True)  # granted within the write
            assert await outside("RotationControlGranted").read_value()
        finally:
            await client.disconnect()

    state = {"beating": True}
    try:
        asyncio.run(session())
    finally:
        codes = bridge.stop(), node.stop()  # both stopped whatever the first says
    assert codes == (0, 0), node.output
    assert timings["granted after"] < 0.1, timings
    assert timings["dropped after"] < 0.5 + 0.1, timings  # MaxRefreshDelay + 100 ms after the last beat it took
    rows = read_samples(bag).rows
    speed = rows["surface_speed"]
    top = int(np.argmax(speed))
    assert speed[top] == pytest.approx(4 * math.pi, rel=1e-9)  # 120 rpm, reached
    between = (speed > 2 * math.pi + 0.5) & (speed < 4 * math.pi - 0.5)
    rising, falling = between & (np.arange(len(speed)) < top), between & (np.arange(len(speed)) > top)
    assert np.polyfit(rows["time"][rising], speed[rising], 1)[0] == pytest.approx(4.0, rel=0.02)
    assert np.polyfit(rows["time"][falling], speed[falling], 1)[0] == pytest.approx(-4.0, rel=0.02)  # safe state
    assert speed[-1] == 0.0


@pytest.mark.parametrize("args,said", [
    (["--port", "70000"], "--port 70000: expected a port in [1, 65535]"),
    (["--certificate", "no/such.der", "--private-key", "no/such.pem"], "--certificate no/such.der: no such file"),
    (["--host", "10.255.255.1"], "--host 10.255.255.1: beyond loopback the bridge needs --certificate"),
    (["--topics", "measured/surface/torque", "bit/rpmm"], "--topics bit/rpmm: not a topic the bridge serves"),
])
def test_bad_bridge_arguments_are_one_line_and_exit_2(args, said):
    result = tool("drill_sim_opcua", *args, timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and said in result.stderr, result.stderr


def test_topics_limits_what_the_bridge_serves_and_its_manifest(tmp_path):
    """--topics: the bridge serves the measurements of the topics given, and its manifest knows only those (and
    the set-points): a SPARQL query for every measurement finds the two asked for (a leading slash or none).
    No node runs: each says OPC UA's BadWaitingForInitialData, not a good 0.0, and its validity signal false."""
    bridge = Bridge(tmp_path, "--topics", "/measured/surface/torque", "hole/depth")

    async def session() -> tuple[list, list]:
        client = await connected(bridge.port)
        try:
            rows = await resolve(client, PREFIX + "SELECT ?signal WHERE { ?dp a ddhub:Measurement ; "
                                 "ddhub:HasDynamicValue ?signal . }")
            states = []
            for row in rows:
                variable = await node_of(client, row)
                validity = client.get_node(ua.NodeId(row["ID"] + "_validitySignal", variable.nodeid.NamespaceIndex))
                states.append(((await variable.read_data_value(raise_on_bad_status=False)).StatusCode.name,
                               await validity.read_value()))
            return rows, states
        finally:
            await client.disconnect()

    try:
        rows, states = asyncio.run(session())
    finally:
        assert bridge.stop() == 0
    assert states == [("BadWaitingForInitialData", False)] * len(rows), states
    served = {signal.node_id for signal in MEASUREMENTS
              if signal.topic.name in ("measured/surface/torque", "hole/depth")}
    assert len(served) >= 2 and {row["ID"] for row in rows} == served, rows


def test_with_a_certificate_only_an_encrypted_session_gets_in(tmp_path):
    """Security: given --certificate and --private-key the bridge offers Basic256Sha256 Sign&Encrypt alone and no
    anonymous identity: a client without security is turned away, one with its own certificate and the
    server's, signing and encrypting, connects and resolves a query."""
    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
    from cryptography.x509.oid import ExtendedKeyUsageOID

    def certificate(name: str, uri: str, use) -> tuple:
        key, cert = tmp_path / f"{name}.pem", tmp_path / f"{name}.der"
        asyncio.run(setup_self_signed_certificate(key, cert, uri, "localhost", [use], {"commonName": name}))
        return cert, key

    server_cert, server_key = certificate("server", "urn:freeopcua:python:server", ExtendedKeyUsageOID.SERVER_AUTH)
    client_cert, client_key = certificate("client", "urn:drill_sim:test", ExtendedKeyUsageOID.CLIENT_AUTH)
    bridge = Bridge(tmp_path, "--certificate", str(server_cert), "--private-key", str(server_key))

    async def sessions() -> list:
        plain = UaClient(f"opc.tcp://127.0.0.1:{bridge.port}/", timeout=10)
        secure = UaClient(f"opc.tcp://127.0.0.1:{bridge.port}/", timeout=10)
        secure.application_uri = "urn:drill_sim:test"
        await secure.set_security(SecurityPolicyBasic256Sha256, str(client_cert), str(client_key),
                                  server_certificate=str(server_cert))
        secure.set_user("driller")
        await connected(bridge.port, secure)
        try:
            endpoints = await plain.connect_and_get_server_endpoints()
            assert endpoints and all(e.SecurityMode == ua.MessageSecurityMode.SignAndEncrypt
                                     and e.SecurityPolicyUri.endswith("#Basic256Sha256") for e in endpoints)
            assert not any(t.TokenType == ua.UserTokenType.Anonymous for e in endpoints for t in e.UserIdentityTokens)
            with pytest.raises(ua.UaError, match="No matching endpoints"):
                await plain.connect()  # no security: nothing to connect to
            return await resolve(secure, PREFIX + "SELECT ?signal WHERE { ?dp a ddhub:Measurement ; a "
                                 "ddhub:HookLoad ; ddhub:HasDynamicValue ?signal . }")
        finally:
            await secure.disconnect()

    try:
        rows = asyncio.run(sessions())
    finally:
        assert bridge.stop() == 0
    assert len(rows) == 1, rows


# --- the official D-WIS client, unchanged (dwis-client, the Python port of the C# DWIS.Client) -------------------
# The classes each measurement has, typed here from docs/opcua.md's table (not read from the bridge's own table).
DOCUMENTED_CLASSES = {"HookLoad": "HookLoad", "SurfaceTorque": "SurfaceTorque", "SurfaceRPM": "SurfaceRPM",
                      "WOB": "WOB", "BitDepth": "BitDepth", "HoleDepth": "HoleDepth", "HookPosition": "HookPosition",
                      "HookVelocity": "HookVelocity", "ROP": "ROP", "SPP": "SPP", "FlowRateIn": "FlowRateIn",
                      "FlowRateOut": "FlowRateOut"}
STYLES = {  # the D-WIS vocabulary's examples (rdf:type) and the ADCS demonstrator's manifests (BelongsToClass)
    "rdf:type": "SELECT ?signal WHERE {{ ?dp rdf:type ddhub:{c} . ?dp rdf:type ddhub:Measurement . "
                "?dp ddhub:HasDynamicValue ?signal . }}",
    "BelongsToClass": "SELECT ?signal WHERE {{ ?dp ddhub:BelongsToClass ddhub:{c} . ?dp ddhub:BelongsToClass "
                      "ddhub:Measurement . ?dp ddhub:HasDynamicValue ?signal . }}",
}
ADVISOR = {  # an advisory application's manifest: one provided variable, a recommended rpm, with its classes
    "ManifestName": "Advisor", "Provider": {"Name": "drill_sim test", "Company": ""}, "InjectionInformation": {},
    "ProvidedVariables": [{"VariableID": "RecommendedRPM", "DataType": "double", "InitialValue": "0"}],
    "InjectedNodes": [{"BrowseName": "RecommendedRPM", "UniqueName": "RecommendedRPM",
                       "TypeDictionaryURI": "http://ddhub.no/DrillingDataPoint"}],
    "InjectedReferences": [
        {"Subject": {"NameSpace": "Nodes", "ID": "RecommendedRPM"}, "VerbURI": "http://ddhub.no/HasDynamicValue",
         "Object": {"NameSpace": "ProvidedVariables", "ID": "RecommendedRPM"}},
        {"Subject": {"NameSpace": "Nodes", "ID": "RecommendedRPM"}, "VerbURI": "http://ddhub.no/BelongsToClass",
         "Object": {"NameSpace": "http://ddhub.no/", "ID": "http://ddhub.no/SurfaceRPMSetPoint"}},
        {"Subject": {"NameSpace": "Nodes", "ID": "RecommendedRPM"}, "VerbURI": "http://ddhub.no/BelongsToClass",
         "Object": {"NameSpace": "http://ddhub.no/", "ID": "http://ddhub.no/Advice"}}],
}


def test_the_official_dwis_client_queries_reads_registers_injects_and_resolves(tmp_path):
    """dwis-client against the bridge, as a D-WIS application calls it: get_query_result for every measurement in
    both query styles resolves exactly one signal, which read_any_variables reads equal to one of the node's
    samples; get_resources gives individuals and sentences; register_query gives its initial diff, and later the
    diff of a manifest an application injected, whose variable is then found by query and written by its
    provider; an acquisition file of two items resolves. A bad query is refused, not answered empty."""
    from dwis_client import DwisClientConfiguration, DwisClientError, DwisNodeId, OpcUaDwisClient
    from dwis_client import ProvidedVariableWrite

    bag = tmp_path / "bag"
    node = NodeProcess(tmp_path, *RIG, "sim.real_time_factor:=1.0", f"record.path:={bag}")
    bridge = Bridge(tmp_path)
    found: dict[str, dict[str, tuple[str, str]]] = {}
    read: dict[str, float] = {}
    state: dict[str, object] = {}

    async def application() -> None:
        await connected(bridge.port)  # up
        config = DwisClientConfiguration(server_address=f"opc.tcp://127.0.0.1:{bridge.port}/")
        async with OpcUaDwisClient(config) as client:
            await asyncio.sleep(3.0)  # read-outs flowing
            for style, template in STYLES.items():
                for signal, dwis_class in DOCUMENTED_CLASSES.items():
                    result = await client.get_query_result(PREFIX + template.format(c=dwis_class))
                    found.setdefault(signal, {})[style] = tuple(
                        (item.namespace, item.identifier) for row in result.results for item in row.items)
            for signal, styles in found.items():
                [(namespace, identifier)] = styles["rdf:type"]
                values = await client.read_any_variables(
                    [DwisNodeId(await client.get_namespace_index(namespace), identifier)])
                read[signal] = values[0] if values else None
            resources = await client.get_resources()
            state["individuals"] = {(i.node_identifier.identifier, i.type_dictionary_uri)
                                    for i in resources.ddhub_individuals}
            state["sentences"] = {(s.subject.node_identifier.identifier, s.verb.rsplit("/", 1)[1],
                                   s.object.node_identifier.identifier) for s in resources.ddhub_sentences}
            diffs: list = []
            registration = await client.register_query(
                PREFIX + "SELECT ?signal WHERE { ?dp ddhub:BelongsToClass ddhub:SurfaceRPMSetPoint . "
                "?dp ddhub:HasDynamicValue ?signal . }", diffs.append)
            state["initial"] = [(i.namespace, i.identifier) for row in registration.initial_diff.added
                                for i in row.items]
            injected = await client.inject(json.dumps(ADVISOR))
            state["injected"] = injected.success
            state["written"] = await client.update_provided_variables([ProvidedVariableWrite("RecommendedRPM", 95.5)])
            advice = await client.get_query_result(PREFIX + "SELECT ?signal WHERE { ?dp ddhub:BelongsToClass "
                                                   "ddhub:Advice . ?dp ddhub:HasDynamicValue ?signal . }")
            [[item]] = [row.items for row in advice.results]
            state["advice"] = await client.read_any_variables(
                [DwisNodeId(await client.get_namespace_index(item.namespace), item.identifier)])
            for _ in range(100):  # the diff is notified on the registration's QueryResultID
                if diffs:
                    break
                await asyncio.sleep(0.05)
            state["later"] = [[(i.namespace, i.identifier) for i in row.items] for d in diffs for row in d.added]
            acquisition = json.dumps([
                {"Name": "hookload", "Criterias": [{"CriteriaIndex": 0, "Classes": ["HookLoad", "Measurement"]}]},
                {"Name": "spp", "Criterias": [{"CriteriaIndex": 0, "SPARQL": PREFIX + STYLES["rdf:type"].format(
                    c="SPP")}]}])
            resolved = await client.resolve_acquisition_file(acquisition)
            state["acquired"] = {r.name: [(c.signal_id.identifier, c.data_point_id.identifier, c.signal_defined)
                                          for result in r.item_results for c in result.criteria_results]
                                 for r in resolved.resolutions}
            with pytest.raises(DwisClientError):
                await client.get_query_result("SELECT ?x WHERE { this is not SPARQL")

    try:
        asyncio.run(application())
    finally:
        codes = bridge.stop(), node.stop()
    assert codes == (0, 0), node.output
    variables = "http://ddhub.no/drill_sim/Variables/"
    for signal, styles in found.items():  # exactly one signal each way, the same one
        assert styles["rdf:type"] == styles["BelongsToClass"] == ((variables, f"drill_sim.{signal}"),), (signal,
                                                                                                         styles)
    recorded = read_samples(bag)
    # each measurement's source and SI factor, typed from docs/opcua.md's table
    measured = {"HookLoad": ("surface/hook_load", 1.0), "SurfaceTorque": ("surface/torque", 1.0),
                "SurfaceRPM": ("surface/rpm", math.pi / 30.0), "WOB": ("surface/wob", 1.0),
                "HookPosition": ("surface/block_position", 1.0), "HookVelocity": ("surface/block_velocity", 1.0),
                "SPP": ("surface/standpipe_pressure", 1.0), "FlowRateOut": ("surface/flow_out", 1e-3 / 60.0)}
    model = {"BitDepth": ("depth", 1.0), "HoleDepth": ("hole_depth", 1.0), "ROP": ("rate_of_penetration", 1.0),
             "FlowRateIn": ("flow_rate", 1.0)}  # the reader's rows are SI already
    assert set(measured) | set(model) == set(DOCUMENTED_CLASSES)
    for signal in DOCUMENTED_CLASSES:
        made = recorded.measured["measured/" + measured[signal][0]][1] * measured[signal][1] if signal in measured \
            else recorded.rows[model[signal][0]] * model[signal][1]
        assert read[signal] is not None and np.any(np.isclose(made, read[signal], rtol=1e-12, atol=0.0)), (
            signal, read[signal])
    assert ("HookLoad", "http://ddhub.no/DrillingDataPoint") in state["individuals"]
    assert ("HookLoad", "BelongsToClass", "HookLoad") in state["sentences"]
    assert ("HookLoad", "HasDynamicValue", "drill_sim.HookLoad") in state["sentences"]
    assert state["initial"] == [(variables, "drill_sim.SurfaceRPMSetPoint")]
    assert state["injected"] is True and state["written"] is True and state["advice"] == [95.5]
    assert state["later"] == [[("http://ddhub.no/Advisor/ProvidedVariables/", "RecommendedRPM")]], state["later"]
    assert state["acquired"] == {"hookload": [("drill_sim.HookLoad", "HookLoad", True)],
                                 "spp": [("drill_sim.SPP", "SPP", True)]}


def test_dwis_setpoints_obey_the_grants_and_the_watchdog(tmp_path):
    """Session A holds rotation (Int16 heartbeats, as the demonstrator's client writes them) at 2 rad/s; session B's
    SurfaceRPMSetPoint = 15 is refused with BadUserAccessDenied and counted, ActualRotationSpeedSetPoint and the
    drive unmoved. A's heartbeat stops: the watchdog takes the grant, and then any session's SurfaceRPMSetPoint and
    A's speed are refused too. A Double heartbeat is refused (BadTypeMismatch), as the demonstrator declares it."""
    bag = tmp_path / "bag"
    node = NodeProcess(tmp_path, *RIG, "sim.real_time_factor:=1.0", f"record.path:={bag}")
    bridge = Bridge(tmp_path)
    watcher = Client("opcua_grants")
    status: list = []
    watcher.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: status.extend(
        {v.key: v.value for v in s.values} for s in m.status if s.name == "drill_sim: opcua bridge"), 10)
    seen: dict[str, object] = {}

    async def sessions() -> None:
        a, b = await connected(bridge.port), await connected(bridge.port)
        inputs = await a.get_namespace_index("http://ddhub.no/LowLevelInterfaceInSignals/Variables/")
        outputs = await a.get_namespace_index("http://ddhub.no/LowLevelInterfaceOutSignals/Variables/")

        def inside(client, name):
            return client.get_node(ua.NodeId(f"LowLevelInterfaceInSignals.{name}", inputs))

        actual = a.get_node(ua.NodeId("LowLevelInterfaceOutSignals.ActualRotationSpeedSetPoint", outputs))
        beating = {"on": True}

        async def heartbeat() -> None:
            beat = 0
            while beating["on"]:
                beat = (beat + 1) % 255
                await inside(a, "RotationHeartBeat").write_value(ua.Variant(beat, ua.VariantType.Int16))
                await asyncio.sleep(0.1)

        try:
            await asyncio.sleep(2.0)
            with pytest.raises(ua.uaerrors.BadTypeMismatch):
                await inside(a, "RotationHeartBeat").write_value(ua.Variant(3.0, ua.VariantType.Double))
            beats = asyncio.create_task(heartbeat())
            await inside(a, "RequestControlRotation").write_value(True)
            await inside(a, "RequestedRotationAccelerationLimit").write_value(ua.Variant(4.0, ua.VariantType.Double))
            await inside(a, "RequestedRotationSpeed").write_value(ua.Variant(2.0, ua.VariantType.Double))
            await asyncio.sleep(2.0)
            [row] = await resolve(b, PREFIX + "SELECT ?s WHERE { ?dp a ddhub:SurfaceRPMSetPoint ; "
                                  "ddhub:HasDynamicValue ?s . }")
            setpoint_b = await node_of(b, row)
            with pytest.raises(ua.uaerrors.BadUserAccessDenied):
                await setpoint_b.write_value(ua.Variant(15.0, ua.VariantType.Double))
            await asyncio.sleep(1.5)
            seen["held"] = await actual.read_value()
            beating["on"] = False
            await beats
            while await a.get_node(ua.NodeId("LowLevelInterfaceOutSignals.RotationControlGranted",
                                             outputs)).read_value():
                await asyncio.sleep(0.05)
            for client in (a, b):
                with pytest.raises(ua.uaerrors.BadUserAccessDenied):
                    await (await node_of(client, row)).write_value(ua.Variant(6.0, ua.VariantType.Double))
            with pytest.raises(ua.uaerrors.BadUserAccessDenied):
                await inside(a, "RequestedRotationSpeed").write_value(ua.Variant(3.0, ua.VariantType.Double))
            await asyncio.sleep(2.0)
            seen["after trip"] = await actual.read_value()
        finally:
            await a.disconnect()
            await b.disconnect()

    try:
        asyncio.run(sessions())
        watcher.wait_for(lambda: status and status[-1].get("foreign_writes") == "1"
                         and status[-1].get("ungranted_writes") == "3", 10.0, "the bridge's counts")
    finally:
        watcher.close()
        codes = bridge.stop(), node.stop()
    assert codes == (0, 0), node.output
    assert seen == {"held": 2.0, "after trip": 0.0}, seen  # the session's speed, then the safe state
    from drill_sim.bags.simulation_bag import read_run

    rpms = [s.value for s in read_run(bag).setpoints if s.kind == "rpm"]
    assert rpms and max(rpms) == pytest.approx(2.0 * 30.0 / math.pi, rel=1e-12), rpms  # 15 or 6 rad/s never came
    speed = read_samples(bag).rows["surface_speed"]
    assert speed.max() == pytest.approx(2 * math.pi, rel=1e-12)  # the start's 60 rpm; never towards 15 rad/s
    assert np.any(np.isclose(speed, 2.0, rtol=1e-12)) and speed[-1] == 0.0  # held at A's speed, then stopped
