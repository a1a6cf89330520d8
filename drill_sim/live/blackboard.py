"""The D-WIS blackboard's methods over drill_sim's manifest, answered with the blackboard's own DTOs (DWIS.API.DTO,
as the official clients read them: the C# DWIS.Client and its Python port ``dwis-client``), docs/opcua.md.

Plain Python over an rdflib graph: the OPC UA bridge calls it and creates what an ``Inject`` asks for. Each method
takes the JSON or SPARQL a client sends and gives the JSON the blackboard answers, or raises ``BlackboardError``
with one line saying why (the bridge turns that into a bad OPC UA status, so a client is never handed an empty
answer it would take for "nothing found").
"""
from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from rdflib import RDF, Graph, Literal, URIRef

from drill_sim.live.manifest import DDHUB

DYNAMIC_VALUE = DDHUB.HasDynamicValue
# a provided variable's DataType as a manifest names it -> the OPC UA type the bridge gives it (C#'s names; a char is
# a UTF-16 code unit, OPC UA's UInt16)
DATA_TYPES = {"double": "Double", "float": "Float", "boolean": "Boolean", "bool": "Boolean", "short": "Int16",
              "ushort": "UInt16", "int": "Int32", "uint": "UInt32", "long": "Int64", "ulong": "UInt64",
              "string": "String", "char": "UInt16", "byte": "Byte", "sbyte": "SByte"}


class BlackboardError(ValueError):
    """A request the blackboard cannot answer: bad JSON, a DTO of the wrong shape, a SPARQL rdflib cannot run."""


def node_identifier(uri: str) -> dict[str, str]:
    """A URI as the blackboard's ``NodeIdentifier``: its namespace (up to the last ``/`` or ``#``) and its ID."""
    cut = max(uri.rfind("/"), uri.rfind("#")) + 1
    return {"NameSpace": uri[:cut], "ID": uri[cut:]}


@dataclass(frozen=True)
class ProvidedVariable:
    """A variable an injected manifest provides: where the bridge creates it and its type."""

    namespace: str
    identifier: str
    data_type: str   # an OPC UA type name (DATA_TYPES' values)
    initial: str


@dataclass
class Injection:
    """What an accepted ``Inject`` adds: the namespaces to register, the variables to create, and the answer (a
    ``ManifestInjectionResult``) once the bridge knows the namespaces' indexes."""

    nodes_namespace: str
    variables_namespace: str
    variables: list[ProvidedVariable]
    node_names: list[str]

    def result(self, index: Callable[[str], int]) -> dict[str, Any]:
        nodes, variables = index(self.nodes_namespace), index(self.variables_namespace)
        return {"Success": True, "InjectedVariableNamespace": self.variables_namespace,
                "InjectedNodesNamespace": self.nodes_namespace, "ProvidedVariablesNamespace": self.variables_namespace,
                "InjectedVariables": [],
                "InjectedNodes": [{"ManifestItemID": name, "InjectedID": {"NameSpaceIndex": nodes, "ID": name}}
                                  for name in self.node_names],
                "ProvidedVariables": [{"ManifestItemID": v.identifier, "InjectedID": {
                    "NameSpaceIndex": variables, "ID": v.identifier}} for v in self.variables]}


@dataclass
class Registration:
    """A registered query: its SPARQL and the rows last sent (the next diff is against them)."""

    sparql: str
    rows: list[tuple]
    result_node: str  # the String variable its diffs are written to, as a NodeId string


@dataclass
class Blackboard:
    graph: Graph
    queries: dict[str, Registration] = field(default_factory=dict)
    manifests: set[str] = field(default_factory=set)

    # --- queries -------------------------------------------------------------------------------------------
    def _rows(self, sparql: str) -> tuple[list[str], list[tuple]]:
        try:
            result = self.graph.query(sparql)
            rows = [tuple(row) if isinstance(row, tuple) else (row,) for row in result]
        except Exception as error:  # rdflib raises pyparsing's and its own errors alike  # noqa: BLE001
            raise BlackboardError("SPARQL: " + " ".join(str(error).split())[:200]) from None
        return [str(name) for name in (result.vars or [])], rows

    @staticmethod
    def _items(row: tuple) -> dict[str, list]:
        """A result row as a ``QueryResultRow``: a URI as its NodeIdentifier, a literal with no namespace, an
        unbound variable null."""
        return {"Items": [node_identifier(str(v)) if isinstance(v, URIRef) else
                          {"NameSpace": None, "ID": str(v)} if isinstance(v, Literal) else None for v in row]}

    def resolve_query(self, sparql: str) -> dict[str, Any]:
        """``ResolveQuery``: a ``QueryResult`` (the query's variables, then one row of items per result row)."""
        header, rows = self._rows(sparql)
        return {"VariablesHeader": header, "Results": [self._items(row) for row in rows]}

    def register_query(self, sparql: str, result_node: Callable[[str], str]) -> tuple[str, dict[str, Any]]:
        """``RegisterQuery``: the query's id and its initial ``QueryResultsDiff`` (every row added);
        ``result_node(id)`` names the variable later diffs go to."""
        _, rows = self._rows(sparql)
        query_id = f"query{len(self.queries) + 1}"
        registration = Registration(sparql, rows, result_node(query_id))
        self.queries[query_id] = registration
        return query_id, self._diff(query_id, registration, rows, [])

    def unregister_query(self, query_id: str) -> bool:
        return self.queries.pop(query_id, None) is not None

    def _diff(self, query_id: str, registration: Registration, added: Iterable[tuple],
              removed: Iterable[tuple]) -> dict[str, Any]:
        return {"QueryID": query_id, "QueryResultID": registration.result_node,
                "Added": [self._items(row) for row in added], "Removed": [self._items(row) for row in removed]}

    def changed_queries(self) -> list[tuple[str, str]]:
        """After the graph grew: each registered query whose rows changed, with its diff's JSON for its variable."""
        changes = []
        for query_id, registration in self.queries.items():
            _, rows = self._rows(registration.sparql)
            added = [row for row in rows if row not in registration.rows]
            removed = [row for row in registration.rows if row not in rows]
            if added or removed:
                registration.rows = rows
                changes.append((registration.result_node,
                                json.dumps(self._diff(query_id, registration, added, removed))))
        return changes

    # --- resources ------------------------------------------------------------------------------------------
    def resources(self) -> dict[str, Any]:
        """``GetResources``: a ``ResourceFile``, each individual of the graph with its type (a data point's
        DrillingDataPoint before its classes) and each sentence between two individuals."""
        types: dict[URIRef, str | None] = {}
        for subject, kind in self.graph.subject_objects(RDF.type):
            if types.get(subject) != str(DDHUB.DrillingDataPoint):
                types[subject] = str(kind)

        def individual(uri: URIRef) -> dict[str, Any]:
            return {"NodeIdentifier": node_identifier(str(uri)), "TypeDictionaryURI": types.get(uri)}

        sentences = [{"Subject": individual(s), "Object": individual(o), "Verb": str(p)}
                     for s, p, o in sorted(self.graph) if p != RDF.type and isinstance(o, URIRef)]
        return {"DDHubIndividuals": [individual(uri) for uri in sorted(types)], "DDHubSentences": sentences}

    # --- acquisition files ----------------------------------------------------------------------------------
    def resolve_acquisition(self, text: str, index: Callable[[str], int]) -> dict[str, Any]:
        """``Resolve``: an ``AcquisitionFile`` (a bare array of items, each with criteria by classes or by SPARQL)
        as an ``AcquisitionFileResult``: per item and criterion, each data point found and its signal."""
        items = _json(text, list, "an AcquisitionFile (a JSON array of items)")
        resolutions = []
        for item in items:
            if not isinstance(item, dict):
                raise BlackboardError("an acquisition item must be a JSON object")
            results = []
            for criterion in item.get("Criterias") or []:
                signals = self._criterion_signals(criterion)
                results.append({"Index": int(criterion.get("CriteriaIndex", 0)), "CriteriaResults": [
                    {"DataPointID": _dwis_node(point, index), "SignalID": _dwis_node(signal, index),
                     "SignalDefined": True} for point, signal in signals]})
            resolutions.append({"Name": item.get("Name"), "ITemResults": results})
        return {"Resolutions": resolutions}

    def _criterion_signals(self, criterion: Any) -> list[tuple[URIRef, URIRef]]:
        """The (data point, signal) pairs a criterion names: by its SPARQL (each row's signals, a signal being the
        value of a data point's HasDynamicValue) or by its classes (the data points of every class)."""
        if not isinstance(criterion, dict):
            raise BlackboardError("an acquisition criterion must be a JSON object")
        sparql = criterion.get("SPARQL")
        if sparql:
            _, rows = self._rows(sparql)
            found = []
            for row in rows:
                for value in row:
                    for point in self.graph.subjects(DYNAMIC_VALUE, value) if isinstance(value, URIRef) else ():
                        if (point, value) not in found:
                            found.append((point, value))
            return found
        classes = [DDHUB[c] if "://" not in c else URIRef(c) for c in criterion.get("Classes") or []]
        if not classes:
            raise BlackboardError("an acquisition criterion needs Classes or SPARQL")
        points = set.intersection(*(set(self.graph.subjects(DDHUB.BelongsToClass, c)) for c in classes))
        return sorted((point, signal) for point in points for signal in self.graph.objects(point, DYNAMIC_VALUE))

    # --- manifests ------------------------------------------------------------------------------------------
    def inject(self, text: str) -> Injection:
        """``Inject``: a client's ``ManifestFile`` into the graph. Its nodes, provided variables and references
        join drill_sim's, in namespaces of the manifest's own (``http://ddhub.no/<ManifestName>/<alias>/``), so
        that its signals are found by query like drill_sim's; the bridge creates the provided variables."""
        manifest = _json(text, dict, "a ManifestFile (a JSON object)")
        name = manifest.get("ManifestName")
        if not isinstance(name, str) or not name.strip() or "/" in name:
            raise BlackboardError("ManifestName: a non-empty name without '/' is required")
        if name in self.manifests or name == "drill_sim":
            raise BlackboardError(f"ManifestName {name}: a manifest of that name is injected already")
        if manifest.get("InjectedVariables"):
            raise BlackboardError("InjectedVariables (mapping another server's nodes) are not supported: "
                                  "provide the variables (ProvidedVariables)")
        info = manifest.get("InjectionInformation") or {}
        base = f"http://ddhub.no/{name}/"
        aliases = {info.get("InjectedNodesNamespaceAlias") or "Nodes": base + "Nodes/",
                   info.get("ProvidedVariablesNamespaceAlias") or "ProvidedVariables": base + "ProvidedVariables/",
                   info.get("InjectedVariablesNamespaceAlias") or "Variables": base + "Variables/",
                   info.get("InjectedVocabularyNamespaceAlias") or "Vocabulary": base + "Vocabulary/"}
        nodes_ns = aliases[info.get("InjectedNodesNamespaceAlias") or "Nodes"]
        variables_ns = aliases[info.get("ProvidedVariablesNamespaceAlias") or "ProvidedVariables"]
        triples, variables, node_names = [], [], []
        for variable in manifest.get("ProvidedVariables") or []:
            identifier = str(variable.get("VariableID") or "")
            kind = DATA_TYPES.get(str(variable.get("DataType") or "").lower())
            if not identifier or kind is None:
                raise BlackboardError(f"ProvidedVariables {identifier or '?'}: a VariableID and a DataType of "
                                      f"{', '.join(sorted(DATA_TYPES))} are required")
            variables.append(ProvidedVariable(variables_ns, identifier, kind, str(variable.get("InitialValue") or "")))
            triples.append((URIRef(variables_ns + identifier), RDF.type, DDHUB.DynamicDrillingSignal))
        for node in manifest.get("InjectedNodes") or []:
            local = str(node.get("UniqueName") or node.get("BrowseName") or "")
            if not local:
                raise BlackboardError("InjectedNodes: each needs a BrowseName or UniqueName")
            node_names.append(local)
            if node.get("TypeDictionaryURI"):
                triples.append((URIRef(nodes_ns + local), RDF.type, _uri(str(node["TypeDictionaryURI"]))))
        for reference in manifest.get("InjectedReferences") or []:
            try:
                triples.append((_resolve(reference["Subject"], aliases), _uri(str(reference["VerbURI"])),
                                _resolve(reference["Object"], aliases)))
            except (KeyError, TypeError):
                raise BlackboardError("InjectedReferences: each needs a Subject, a VerbURI and an Object") from None
        for triple in triples:
            self.graph.add(triple)
        self.manifests.add(name)
        return Injection(nodes_ns, variables_ns, variables, node_names)


def _json(text: str, kind: type, what: str) -> Any:
    try:
        value = json.loads(text)
    except (TypeError, json.JSONDecodeError):
        raise BlackboardError(f"expected {what}: not JSON") from None
    if not isinstance(value, kind):
        raise BlackboardError(f"expected {what}")
    return value


def _uri(text: str) -> URIRef:
    """A class or verb as a manifest gives it: a whole URI, or a name of the D-WIS vocabulary."""
    return URIRef(text) if "://" in text else DDHUB[text]


def _resolve(identifier: Any, aliases: dict[str, str]) -> URIRef:
    """A manifest's NodeIdentifier as a URI: an ID that is a URI already stays; otherwise the namespace (one of
    the manifest's aliases, or a namespace URI) before it."""
    local, namespace = str(identifier["ID"]), str(identifier.get("NameSpace") or "")
    if "://" in local:
        return URIRef(local)
    return URIRef(aliases.get(namespace, namespace) + local)


def _dwis_node(uri: URIRef, index: Callable[[str], int]) -> dict[str, Any]:
    """A URI as a ``DWISNodeID`` (the namespace's index on this server, the ID)."""
    identifier = node_identifier(str(uri))
    return {"NameSpaceIndex": index(identifier["NameSpace"]), "ID": identifier["ID"]}
