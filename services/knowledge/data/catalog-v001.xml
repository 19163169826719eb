<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<!-- Lets Protégé resolve owl:imports of the TOSM T-box offline (File > Open paper_site.ttl). -->
<catalog prefer="public" xmlns="urn:oasis:names:tc:entity:xmlns:xml:catalog">
    <uri name="https://w3id.org/tosmnav/tosm" uri="../ontology/tosm.ttl"/>
</catalog>
