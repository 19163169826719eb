"""SPARQL limits checked before the parser: depth, size, tokens, SERVICE and LOAD.

The texts of the deep cases kill a process that parses them (SIGSEGV in Oxigraph's recursive
parser): these tests pass only because the check refuses them first."""

from __future__ import annotations

from functools import cache

import pytest

from schemas import ErrorCode, Keys, TosmError
from services.common.bus import Request
from services.knowledge.core import KnowledgeCore
from services.knowledge.handlers import KnowledgeHandlers
from services.knowledge.sites import resolve_site
from services.knowledge.sparql_limits import SparqlLimits, check, lex

KEYS = Keys("tosm")
DEEP_GROUPS = "SELECT * WHERE " + "{" * 2500 + " ?s ?p ?o " + "}" * 2500
DEEP_PARENS = "SELECT * WHERE { FILTER(" + "(" * 20000 + "1" + ")" * 20000 + ") }"
DEEP_UPDATE = "INSERT { <urn:a> <urn:b> <urn:c> } WHERE " + "{" * 2500 + " ?s ?p ?o " + "}" * 2500


@cache
def _site() -> str:
    return resolve_site("paper").turtle


@pytest.fixture
def handlers() -> KnowledgeHandlers:
    return KnowledgeHandlers(KnowledgeCore(_site(), site_name="paper"), KEYS)


def _refused(fn, key: str, text: str) -> TosmError:
    with pytest.raises(TosmError) as exc:
        fn(Request(key=key, payload=text.encode()))
    return exc.value


def test_depth_counts_every_bracket_kind_and_skips_strings_iris_and_comments() -> None:
    assert lex("SELECT * WHERE { { ?s ?p ?o } }").depth == 2
    assert lex("SELECT * WHERE { FILTER((1)) ?s ?p [ ?q ?o ] }").depth == 3
    assert lex('SELECT * WHERE { ?s ?p "{{{{((((" }').depth == 1
    assert lex("SELECT * WHERE { ?s ?p '''{{{\n((( ''' }").depth == 1
    assert lex('SELECT * WHERE { ?s ?p "a \\" {{{{" }').depth == 1  # an escaped quote does not end it
    assert lex("SELECT * WHERE { # {{{{{{\n ?s ?p ?o }").depth == 1
    assert lex("SELECT * WHERE { <http://x/{{{> ?p ?o }").depth == 4  # `{` cannot be in an IRI: it is code
    assert lex("SELECT * WHERE { <http://x/a#b> ?p ?o } # x").depth == 1  # `#` in an IRI is no comment


def test_depth_cannot_hide_behind_what_might_not_be_an_iri_or_a_name() -> None:
    # `?a<?b+((1))>0` is an IRI to a lexer, a comparison to the parser: its openers count
    assert lex("SELECT * WHERE { FILTER(?a<?b+((((1))))>0) }").depth >= 5
    # and closers inside one do not cancel real openers (`((<x:))>` repeated would hide depth)
    assert lex("SELECT * WHERE { FILTER(" + "((<x:))>" * 50 + ")" * 100 + ") }").depth >= 100
    # an escaped quote in a prefixed name (PN_LOCAL_ESC) does not start a string
    assert lex("SELECT * WHERE { ?s ex:a\\' " + "{" * 40 + " ?s ?p ?o " + "}" * 40 + " }").depth == 41


def test_deep_nesting_is_refused_before_the_parser_on_both_keys(handlers: KnowledgeHandlers) -> None:
    for text in (DEEP_GROUPS, DEEP_PARENS):
        err = _refused(handlers.sparql, KEYS.sparql, text)
        assert err.code is ErrorCode.TOO_LARGE and "deep; the limit is 64" in err.message, err.message
    err = _refused(handlers.sparql_update, KEYS.sparql_update, DEEP_UPDATE)
    assert err.code is ErrorCode.TOO_LARGE and "--sparql-max-depth" in err.message
    assert handlers.core.revision == 0


def test_long_operator_chains_are_refused_by_the_token_limit(handlers: KnowledgeHandlers) -> None:
    chain = "SELECT * WHERE { " + " ".join(f"BIND({i} AS ?b{i})" for i in range(5000)) + " }"
    err = _refused(handlers.sparql, KEYS.sparql, chain)
    assert err.code is ErrorCode.TOO_LARGE and "tokens; the limit is 20000" in err.message
    plus = "SELECT * WHERE { FILTER(" + "+".join(["1"] * 15000) + ") }"
    assert _refused(handlers.sparql, KEYS.sparql, plus).code is ErrorCode.TOO_LARGE


def test_size_limit_and_raised_limits(handlers: KnowledgeHandlers) -> None:
    big = "SELECT * WHERE { ?s ?p ?o } " + "#" * (300 * 1024)
    err = _refused(handlers.sparql, KEYS.sparql, big)
    assert err.code is ErrorCode.TOO_LARGE and "--sparql-max-bytes" in err.message
    roomy = KnowledgeHandlers(handlers.core, KEYS, limits=SparqlLimits(max_bytes=1 << 20, max_depth=200))
    ok = roomy.sparql(Request(key=KEYS.sparql, payload=("SELECT * WHERE " + "{" * 100 + " ?s ?p ?o " + "}" * 100
                                                         + " LIMIT 1").encode()))
    assert ok.ok and b'"bindings"' in ok.payload
    with pytest.raises(ValueError, match="max_depth must be at least 1"):
        SparqlLimits(max_depth=0)
    with pytest.raises(ValueError, match="timeout_s must be positive"):
        SparqlLimits(timeout_s=0.0)


def test_ordinary_queries_pass_untouched(handlers: KnowledgeHandlers) -> None:
    q = ('PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?p (COUNT(?o) AS ?n) WHERE { '
         '?s a tosm:Place ; ?p ?o . FILTER(?o != "x" && (?p != tosm:name || !BOUND(?o))) } GROUP BY ?p')
    assert lex(q).depth == 4 and lex(q).service == ()
    r = handlers.sparql(Request(key=KEYS.sparql, payload=q.encode()))
    assert r.ok and r.encoding == "application/sparql-results+json"


def test_service_and_load_are_found_as_keywords_only() -> None:
    assert lex("SELECT * WHERE { sErViCe <http://h:1/s> { ?s ?p ?o } }").service == ("http://h:1/s",)
    assert lex("SELECT * WHERE { SERVICE SILENT <http://h/> { ?s ?p ?o } }").service == ("http://h/",)
    assert lex("SELECT * WHERE { SERVICE ?x { ?s ?p ?o } }").service == ("?x",)
    assert lex("LOAD SILENT <http://h/d.ttl> INTO GRAPH <urn:g>").load == ("http://h/d.ttl",)
    quiet = ('PREFIX service: <urn:s:> SELECT ?service ?load WHERE { ?service service:load "SERVICE <http://h/>" . '
             "?s <http://x/SERVICE> ?load } # SERVICE <http://h/>\n")
    assert lex(quiet).service == () and lex(quiet).load == ()


def test_service_and_load_are_off_unless_the_site_lists_the_iri() -> None:
    q = "SELECT * WHERE { SERVICE <http://127.0.0.1:8890/sparql> { ?s ?p ?o } }"
    with pytest.raises(TosmError) as exc:
        check(q, SparqlLimits())
    assert exc.value.code is ErrorCode.FORBIDDEN and "--sparql-allow-service" in exc.value.message
    check(q, SparqlLimits(allow_service=("http://127.0.0.1:8890/sparql",)))
    check(q, SparqlLimits(allow_service=("http://127.0.0.1:8890/",)))  # a prefix ending in /
    with pytest.raises(TosmError):
        check(q, SparqlLimits(allow_service=("http://127.0.0.1:8890",)))  # not a prefix: must be exact
    with pytest.raises(TosmError):
        check("SELECT * WHERE { SERVICE ?x { ?s ?p ?o } }", SparqlLimits(allow_service=("http://h/",)))
    with pytest.raises(TosmError) as exc:
        check("LOAD <http://10.0.0.1/x>", SparqlLimits(allow_service=("http://10.0.0.1/",)))
    assert exc.value.code is ErrorCode.FORBIDDEN and "--sparql-allow-load" in exc.value.message
    check("LOAD <http://10.0.0.1/x>", SparqlLimits(allow_load=("http://10.0.0.1/",)))
