-- Materialized marts (warehouse.marts): the derived views every analysis reads, stored as tables
-- `mart_<view>` and filled in the transaction of the facts they come from. The mart tables take
-- their columns from their views (`create table ... as select * from <view> limit 0`), so they are
-- made by warehouse.marts, not here; this table records what each was built from, so that a changed
-- view (or a warehouse from before this migration) gets its mart rebuilt from the view once.
create table mart_definitions (
    mart_name varchar primary key,
    view_name varchar not null,
    definition_digest varchar not null,
    recorded_at timestamp not null default current_timestamp
);
comment on table mart_definitions is 'Materialized marts: the view each mart_<view> table stores and the digest of the view texts it was built from (warehouse.marts).';
comment on column mart_definitions.mart_name is 'The mart table (mart_<view_name>).';
comment on column mart_definitions.view_name is 'The view (sql/views/<view_name>.sql) the mart stores.';
comment on column mart_definitions.definition_digest is
    'SHA-256 of the texts of the view and every view it reads; another digest means rebuild.';
comment on column mart_definitions.recorded_at is 'When the mart was last rebuilt from its view.';
